"""Key files for signed sessions, read and written the same way by the vehicle and the
station: 32 raw bytes, or 64 hex characters (a newline after them allowed), in a file only
its owner can read. A key is never printed: errors name the file, never its content."""

from __future__ import annotations

import argparse
import os
import stat
from dataclasses import dataclass, field

KEY_BYTES = 32


class KeyFileError(ValueError):
    """A key file that cannot be used, said in one line that names the file."""


@dataclass(frozen=True, slots=True)
class SigningKey:
    """A key and its key_id; repr never shows the key."""

    key: bytes = field(repr=False)
    key_id: int = 1
    path: str = ""

    def words(self) -> list[str]:
        """--key and --key-id for a vehicle or a command this one starts (the file, never
        the key)."""
        return key_words_for(self.path, self.key_id)


def read_key(path: str) -> bytes:
    """The 32-byte key in `path`; KeyFileError (one line) for a file others can read, of the
    wrong length or content, or one that cannot be read."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except FileNotFoundError:
        raise KeyFileError(f"{path}: no such key file") from None
    except OSError as err:
        raise KeyFileError(f"{path}: cannot read the key file: {err.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise KeyFileError(f"{path}: is not a file")
        if info.st_mode & 0o077:
            raise KeyFileError(
                f"{path}: group or others can read the key file "
                f"(mode {stat.S_IMODE(info.st_mode):o}): chmod 600 {path}"
            )
        size = info.st_size
        data = os.read(fd, 4 * KEY_BYTES) if size <= 4 * KEY_BYTES else b""
    finally:
        os.close(fd)
    if len(data) == KEY_BYTES:
        return data
    text = data.strip()
    if len(text) == 2 * KEY_BYTES:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise KeyFileError(
        f"{path}: a key file holds {KEY_BYTES} raw bytes or {2 * KEY_BYTES} hex characters "
        f"({size} bytes here)"
    )


def write_key(path: str) -> None:
    """A new random key in `path` (64 hex characters and a newline), mode 0600, never over
    an existing file."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise KeyFileError(f"{path}: exists already (a key is never overwritten)") from None
    except OSError as err:
        raise KeyFileError(f"{path}: cannot write the key file: {err.strerror}") from None
    try:
        os.fchmod(fd, 0o600)  # whatever the umask
        os.write(fd, os.urandom(KEY_BYTES).hex().encode("ascii") + b"\n")
    finally:
        os.close(fd)


def key_file(text: str) -> str:
    """argparse type: a key file that can be used (its key is read again where needed)."""
    try:
        read_key(text)
    except KeyFileError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def key_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 255:
        raise argparse.ArgumentTypeError(f"{text}: a key id is a whole number 0..255")
    return value


def add_key_arguments(ap: argparse.ArgumentParser, who: str) -> None:
    """--key FILE and --key-id N, as every command that reaches a vehicle takes them."""
    ap.add_argument(
        "--key",
        type=key_file,
        metavar="FILE",
        help=f"{who} signed sessions under this key (docs/protocol.md, 'Signed sessions'): "
        "32 raw bytes or 64 hex characters, mode 0600",
    )
    ap.add_argument(
        "--key-id", type=key_id, default=1, metavar="N", help="the key's id (default 1)"
    )


def signing_key(args: argparse.Namespace) -> SigningKey | None:
    """--key and --key-id as parsed (the file was checked then; read again here)."""
    if getattr(args, "key", None) is None:
        return None
    return SigningKey(read_key(args.key), args.key_id, args.key)


def key_words(args: argparse.Namespace) -> list[str]:
    """--key and --key-id again, for a vehicle or a command this one starts."""
    if getattr(args, "key", None) is None:
        return []
    return key_words_for(args.key, args.key_id)


def key_words_for(path: str, key_id: int) -> list[str]:
    return ["--key", os.path.abspath(path), "--key-id", str(key_id)]
