"""Shared test settings: hypothesis runs derandomised so CI results repeat."""

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=200)
settings.register_profile("dev", deadline=None, max_examples=200)
settings.load_profile("ci")


# Every asyncio test runs on the station's own event loop, as `scamp-station run` does: a
# selector loop on the wall clock until a link engages lockstep, then on the vehicle's.
from station.runtime.lockstep import lockstep_loop_factory  # noqa: E402


def pytest_asyncio_loop_factories(config: object, item: object) -> dict[str, object]:
    return {"station-loop": lockstep_loop_factory}


# The suite flies about 180 sessions in these few processes, as a campaign worker flies
# many: what a session's end needs (matplotlib for its pictures, scipy.optimize for the
# props' fit, both in its planning worker) is imported once here, so that each session's
# planning worker, forked from this process, starts with it as it would from a long-lived
# station, where a session run by name imports it while its legs fly.
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot  # noqa: E402
import scipy.optimize  # noqa: E402, F401
