"""Field checks shared by every file reader (vehicle, problem, schedule).

One place decides what a number in a user's file is, so that every reader accepts
the same spellings and refuses the same mistakes with the same words.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from typing import Any

# YAML 1.1 (PyYAML) reads ``1e5`` and ``1.0e-9`` as strings: its float pattern needs a dot
# and a signed exponent. Users write numbers this way, so a string that is a plain decimal
# number is taken as one. Words (``nan``, ``inf``, ``1_000``, ``0x10``) are not.
_DECIMAL = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def as_number(value: Any) -> float | None:
    """``value`` as a float when it is a number (or a decimal string YAML 1.1 left as text).

    Parameters
    ----------
    value : object
        A value read from a YAML file.

    Returns
    -------
    float or None
        None when ``value`` is not a number (booleans are not numbers). The float may
        be infinite or NaN (``.inf``, ``.nan`` in YAML): :func:`finite_number` refuses those.
    """
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:
            return math.inf if value > 0 else -math.inf
    if isinstance(value, str) and _DECIMAL.fullmatch(value.strip()):
        return float(value)
    try:
        import numpy as np

        if isinstance(value, np.number) and not isinstance(value, np.bool_):
            return float(value)
    except ImportError:  # pragma: no cover - numpy is a dependency
        pass
    return None


def finite_number(value: Any, error: type[Exception], where: str, positive: bool = False,
                  nonnegative: bool = False) -> float:
    """Check that ``value`` is a finite number and return it as a float.

    Parameters
    ----------
    value : object
        The value read from the file.
    error : exception class
        Raised with a one-line message (e.g. :class:`~odin_ocp.common.errors.ProblemFileError`).
    where : str
        Names the file and field, e.g. ``"vehicle.yaml: field 'mass'"``.
    positive, nonnegative : bool
        Also require ``value > 0`` / ``value >= 0``.

    Raises
    ------
    error
        ``"<where> must be a finite number, got <value>"`` and the like.
    """
    number = as_number(value)
    if number is None or not math.isfinite(number):
        raise error(f"{where} must be a finite number, got {value!r}")
    if positive and number <= 0:
        raise error(f"{where} must be positive, got {number:g}")
    if nonnegative and number < 0:
        raise error(f"{where} must not be negative, got {number:g}")
    return number


def reject_unknown(document: Mapping, allowed: Iterable[str], error: type[Exception], path: Any,
                   prefix: str = "") -> None:
    """Refuse a mapping holding a key outside ``allowed``, naming the first such key.

    Parameters
    ----------
    document : mapping
        One section of a parsed file.
    allowed : iterable of str
        The keys that section may hold.
    error : exception class
        Raised as ``"<path>: unknown field '<prefix><key>' (known: ...)"``.
    path : path-like
        The file, for the message.
    prefix : str
        Dotted position of the section in the file (``"legs[2]."``).
    """
    allowed = list(allowed)
    unknown = sorted(str(key) for key in document if key not in allowed)
    if unknown:
        raise error(f"{path}: unknown field '{prefix}{unknown[0]}' (known: {', '.join(allowed)})")


#: Most samples one trajectory, run or table may hold: 2 million (about 200 MB of
#: states; 28 hours at 20 Hz). Beyond it an input is a mistake in its units, not a plan.
MAX_SAMPLES = 2_000_000


def check_sample_count(count: float, what: str, hint: str = "") -> int:
    """Refuse, before any array is allocated, a job that asks for more than :data:`MAX_SAMPLES`.

    Parameters
    ----------
    count : float
        Number of samples the job would make (may be fractional or huge).
    what : str
        The job, for the message (``"simulating 1e+09 s at dt = 0.05 s"``).
    hint : str
        What to change, appended to the message.

    Raises
    ------
    SizeError
        One line: the size asked for and the limit.
    """
    from .errors import SizeError

    if not math.isfinite(count) or count > MAX_SAMPLES:
        raise SizeError(f"{what} makes {count:.3g} samples, more than the {MAX_SAMPLES:,} this tool "
                        f"holds{'; ' + hint if hint else ''}")
    return int(count)
