"""One error family for the whole package.

Every error raised on purpose is an :class:`E2EError`. Each concrete class also subclasses the
matching builtin (``ValueError`` or ``OSError``) so ``except ValueError`` keeps working. Messages name
the argument, the bad value and a valid example; the CLIs print them as one line and exit with 2.
"""


class E2EError(Exception):
    """Base class of every error this package raises on purpose. Its message is one line: line
    breaks that came in with the input (a file name, an argument) are shown escaped."""

    def __str__(self):
        return super().__str__().replace("\r", "\\r").replace("\n", "\\n")


class InputError(E2EError, ValueError):
    """A bad argument: wrong shape, NaN, out of range, unknown name."""


class ProgramError(InputError):
    """A sample program that does not parse or names something unknown."""


class FilterFileError(E2EError, OSError):
    """A filter file that is missing, corrupt, tampered with or of the wrong shape."""


class PointsFileError(E2EError, OSError):
    """A points file that is missing, unreadable or not a valid array file."""


class ImageError(E2EError, OSError):
    """An image that cannot be read or written."""


class OutputError(E2EError, OSError):
    """An output that may not or cannot be written: it exists (no ``--force``), it is an input, its
    folder is not writable."""


def check_count(name, value, minimum=1, example=1024):
    """Return ``value`` as int, or raise InputError unless it is an integer >= ``minimum``."""
    try:
        ok = int(value) == value and int(value) >= minimum
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise InputError(f"{name} must be an integer >= {minimum}, got {value!r} (e.g. {name}={example})")
    return int(value)


def shorten(text, limit=200):
    """``text`` cut to about ``limit`` characters, keeping its start and end (for long paths and
    arguments in messages).

    >>> shorten("a" * 30 + "b" * 30, limit=20)
    'aaaaaaaaaaaaa…bbbbb'
    """
    text = str(text)
    return text if len(text) <= limit else text[: limit * 2 // 3] + "…" + text[-(limit // 3 - 1):]


def quote(value, limit=200):
    """``repr(value)`` for an error message, cut to about ``limit`` characters, with the length of
    a long string (a long argument is not echoed whole).

    >>> quote("#000000," * 3)
    "'#000000,#000000,#000000,'"
    >>> quote("x" * 1000, limit=20)
    "'xxxxxxxxxxxx…xxxx' (1000 characters)"
    """
    text = repr(value)
    if len(text) <= limit:
        return text
    return shorten(text, limit) + (f" ({len(value)} characters)" if isinstance(value, str) else "")


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, with what the run left behind (e.g. a checkpoint kept for resuming) as its message;
    the CLIs print it instead of "no output was written"."""
