"""The Foxglove layout for a session (docs/foxglove-layout.json), built with the SDK's own
layout types so that it names the channels session.mcap has: a 3D panel following the
vehicle, plots of the commands and of gamma against its targets, the log.

`python -m station.session.records.foxglove_layout > docs/foxglove-layout.json` writes it again;
a test checks that the file in docs/ is this one."""

from __future__ import annotations

import json

import foxglove.layouts as fl

from .foxglove_record import TARGET, VEHICLE, VEHICLE_TRUE, WORLD

PROP_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
LINE_STYLES = ("solid", "dashed", "dotted", "solid", "dashed", "dotted")
GAMMA_NAMES = ("roll", "pitch", "yaw", "b1", "b2", "b3")


def _scene() -> fl.ThreeDeePanel:
    return fl.ThreeDeePanel(
        title="vehicle (measured; truth dashed when the emulator wrote it)",
        config=fl.ThreeDeeConfig(
            follow_tf=VEHICLE,
            fixed_frame=WORLD,
            follow_mode="follow-position",
            topics={
                "/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                "/pose/measured": fl.BaseRendererPoseTopicSettings(
                    visible=True, type="axis", axis_scale=0.5
                ),
                "/pose/true": fl.BaseRendererPoseTopicSettings(
                    visible=True, type="arrow", color="#000000"
                ),
                "/pose/target": fl.BaseRendererPoseTopicSettings(
                    visible=True, type="axis", axis_scale=0.3
                ),
            },
            transforms={
                f"frame:{name}": fl.BaseRendererLayerSettingsTransform(visible=True)
                for name in (WORLD, VEHICLE, VEHICLE_TRUE, TARGET)
            },
        ),
    )


def _commands() -> fl.PlotPanel:
    return fl.PlotPanel(
        title="prop commands (8-bit)",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(
                    value=f"/commands.cmd[{i}]",
                    label=f"prop {i + 1}",
                    color=PROP_COLOURS[i],
                    line_style=LINE_STYLES[i],  # type: ignore[arg-type]
                    line_interpolation="step",
                )
                for i in range(6)
            ],
            show_legend=True,
            legend_display="top",
        ),
    )


def _gamma() -> fl.PlotPanel:
    series = []
    for i in range(3):
        series.append(
            fl.PlotSeries(
                value=f"/gamma.measured[{i}]", label=GAMMA_NAMES[i], color=PROP_COLOURS[i]
            )
        )
        series.append(
            fl.PlotSeries(
                value=f"/gamma.target[{i}]",
                label=f"target {GAMMA_NAMES[i]}",
                color=PROP_COLOURS[i],
                line_style="dashed",
            )
        )
    return fl.PlotPanel(
        title="gamma 1..3 (rad, world) against the target",
        config=fl.PlotConfig(paths=series, show_legend=True, legend_display="top"),
    )


def layout() -> fl.Layout:
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=3, content=_scene()),
                fl.SplitItem(
                    proportion=2,
                    content=fl.SplitContainer(
                        direction="column",
                        items=[
                            fl.SplitItem(content=_commands()),
                            fl.SplitItem(content=_gamma()),
                            fl.SplitItem(
                                content=fl.LogPanel(
                                    title="events",
                                    config=fl.LogConfig(topic_to_render="/log"),
                                )
                            ),
                        ],
                    ),
                ),
            ],
        )
    )


def layout_json() -> str:
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
