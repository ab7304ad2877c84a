"""Thrust allocation (wrench <-> thrusts), thrust limits, the voltage-to-thrust model and
the PWM command tables.

Wrench order everywhere: ``(F1, F2, F3, tau1, tau2, tau3)`` in the body frame. The
vehicle's configuration matrix B (6 x n) gives wrench = B @ thrusts; a wrench becomes
thrusts by the minimum-norm solution (B's pseudo-inverse; for ODIN, whose matrix is
block-structured, the pseudo-inverse of each thrust control matrix of docs/spec.md
section 3) or, for ``allocation: within_limits`` vehicles, by the least-norm thrusts that
give the wrench within every thruster's limits. Every stage asks this module for the
allocation, its inverse and the limits, so no stage assumes ODIN's 4 + 4 split.
"""

from __future__ import annotations

import numpy as np

from ..common.errors import ScheduleError, ThrusterTableError
from .vehicle import N_THRUSTERS, Vehicle

WRENCH_NAMES = ("F1", "F2", "F3", "tau1", "tau2", "tau3")


def thrust_names(n: int) -> tuple[str, ...]:
    """Column names ``thrust_1 .. thrust_n`` of a vehicle with ``n`` thrusters."""
    return tuple(f"thrust_{i}" for i in range(1, n + 1))


def volt_names(n: int) -> tuple[str, ...]:
    """Column names ``volt_1 .. volt_n``."""
    return tuple(f"volt_{i}" for i in range(1, n + 1))


def pwm_names(n: int) -> tuple[str, ...]:
    """Column names ``pwm_1 .. pwm_n``."""
    return tuple(f"pwm_{i}" for i in range(1, n + 1))


# ODIN's eight (deprecated: use thrust_names(vehicle.n_thrusters)); kept importable.
THRUST_NAMES = thrust_names(N_THRUSTERS)
VOLT_NAMES = volt_names(N_THRUSTERS)
PWM_NAMES = pwm_names(N_THRUSTERS)


def _cached(vehicle: Vehicle, key: str, build):
    # A Vehicle is frozen, so a matrix derived from it never goes stale; simulations
    # allocate every arc, and a pseudo-inverse per arc is measurable.
    value = vehicle.__dict__.get(key)
    if value is None:
        value = build()
        value.setflags(write=False)
        object.__setattr__(vehicle, key, value)
    return value


def n_thrusters(vehicle: Vehicle) -> int:
    """Number of thrusters of a vehicle."""
    return vehicle.n_thrusters


def allocation_matrix(vehicle: Vehicle) -> np.ndarray:
    """The 6 x n configuration matrix B with wrench = B @ thrusts (read-only)."""
    return _cached(vehicle, "_allocation_matrix", lambda: np.array(vehicle.configuration, float))


def allocation_pseudoinverse(vehicle: Vehicle) -> np.ndarray:
    """The n x 6 minimum-norm allocation A = pinv(B): thrusts = A @ wrench (read-only).

    For a block-structured B (ODIN, the BlueROV2 Heavy) this is the pseudo-inverse of each
    block (exactly what docs/spec.md section 3 prescribes, without cross-block round-off).
    """
    def build():
        b = allocation_matrix(vehicle)
        a = np.zeros(b.T.shape)
        for rows, columns in _independent_blocks(b):
            a[np.ix_(columns, rows)] = np.linalg.pinv(b[np.ix_(rows, columns)])
        return a
    return _cached(vehicle, "_allocation_pseudoinverse", build)


def configuration_rank(vehicle: Vehicle) -> int:
    """Rank of the configuration matrix: below 6 the thrusters cannot produce every wrench."""
    cached = vehicle.__dict__.get("_configuration_rank")
    if cached is None:
        cached = int(np.linalg.matrix_rank(allocation_matrix(vehicle), tol=1e-9))
        object.__setattr__(vehicle, "_configuration_rank", cached)
    return cached


def _check_reachable(vehicle: Vehicle, wrench: np.ndarray, thrusts: np.ndarray) -> None:
    """Refuse a wrench an under-actuated vehicle cannot produce: the pseudo-inverse would
    silently give another one (the least-squares nearest)."""
    produced = thrusts @ allocation_matrix(vehicle).T
    miss = np.abs(produced - wrench).reshape(-1, 6)
    scale = np.maximum(1.0, np.abs(wrench).reshape(-1, 6).max(axis=1))
    bad = np.flatnonzero(miss.max(axis=1) > 1e-9 * scale)
    if len(bad):
        row = wrench.reshape(-1, 6)[bad[0]]
        named = ", ".join(f"{n} = {v:g}" for n, v in zip(WRENCH_NAMES, row) if v != 0) or "zero"
        raise ScheduleError(f"vehicle {vehicle.name}: its {vehicle.n_thrusters} thrusters (configuration rank "
                            f"{configuration_rank(vehicle)} < 6) cannot produce the wrench {named}; "
                            "give the thrusts instead")


def _independent_blocks(b: np.ndarray) -> list[tuple[list[int], list[int]]]:
    """Groups (wrench rows, thrusters) of B that share no nonzero entry with any other group."""
    n_rows, n_cols = b.shape
    nonzero = np.abs(b) > 0
    unseen_rows, blocks = set(range(n_rows)), []
    while unseen_rows:
        rows, columns = {unseen_rows.pop()}, set()
        grown = True
        while grown:
            new_columns = {j for j in range(n_cols) if nonzero[list(rows), j].any()} - columns
            columns |= new_columns
            new_rows = {i for i in unseen_rows if nonzero[i, list(columns)].any()} if columns else set()
            unseen_rows -= new_rows
            rows |= new_rows
            grown = bool(new_columns or new_rows)
        blocks.append((sorted(rows), sorted(columns)))
    return blocks


def thruster_groups(vehicle: Vehicle) -> list[tuple[str, list[int]]]:
    """The thrusters by what they push, for a figure: ``[(name, indices)]``, the horizontal ones
    (whose heave share is the smaller part of their force) then the vertical ones, at most four a
    group (ODIN: 1-4 and 5-8; the TAUV 2022 Kingfisher: 1, 4, 5, 8 and 2, 3, 6, 7)."""
    force = np.abs(allocation_matrix(vehicle)[:3])
    vertical = force[2] > np.hypot(force[0], force[1])
    groups = []
    for kind, members in (("horizontal", np.flatnonzero(~vertical)), ("vertical", np.flatnonzero(vertical))):
        for start in range(0, len(members), 4):
            chunk = [int(i) for i in members[start:start + 4]]
            groups.append((f"{kind} {_numbered(chunk)}", chunk))
    return groups


def _numbered(indices: list[int]) -> str:
    numbers = [i + 1 for i in indices]
    if len(numbers) == 1:
        return f"thruster {numbers[0]}"
    if numbers == list(range(numbers[0], numbers[-1] + 1)):
        return f"thrusters {numbers[0]}-{numbers[-1]}"
    return "thrusters " + ", ".join(map(str, numbers))


def thrust_limits(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Lowest (negative: largest reverse) and highest thrust per thruster, N."""
    return -np.asarray(vehicle.thrust_reverse, float), np.asarray(vehicle.thrust_forward, float)


def thrusts_to_wrench(vehicle: Vehicle, thrusts: np.ndarray) -> np.ndarray:
    """Body wrench of thrusts (shape (..., n)) -> (..., 6)."""
    return np.asarray(thrusts, float) @ allocation_matrix(vehicle).T


def wrench_to_thrusts(vehicle: Vehicle, wrench: np.ndarray, limits=None) -> np.ndarray:
    """Thrusts (..., n) that produce the body wrench (..., 6), by the vehicle's allocation.

    ``minimum_norm``: B's pseudo-inverse. ``within_limits``: the same where it keeps every
    thruster within its limits (``limits``: (low, high), default :func:`thrust_limits`);
    elsewhere the least-norm thrusts within the limits that give the wrench exactly (a small
    quadratic programme), or, if none exists, the minimum-norm thrusts (which the limit
    checks then refuse, naming the thruster).
    """
    wrench = np.asarray(wrench, float)
    thrusts = wrench @ allocation_pseudoinverse(vehicle).T
    if configuration_rank(vehicle) < 6:
        _check_reachable(vehicle, wrench, thrusts)
    if vehicle.allocation != "within_limits":
        return thrusts
    low, high = thrust_limits(vehicle) if limits is None else limits
    flat = thrusts.reshape(-1, thrusts.shape[-1])
    rows = wrench.reshape(-1, 6)
    for k in np.flatnonzero(np.any((flat < low - 1e-9) | (flat > high + 1e-9), axis=1)):
        flat[k] = _allocate_within_limits(allocation_matrix(vehicle), rows[k], low, high, flat[k])
    return flat.reshape(thrusts.shape)


def thrust_map_values(vehicle: Vehicle) -> tuple[np.ndarray, float, float, float]:
    """The vehicle's built-in thrust maps a design inverts: the gains ``thruster_gain.g1..`` (n),
    ``reverse_gain.r``, ``thrust_dead_zone.d`` and ``supply_sag.c`` (1/kN)."""
    gains = vehicle.effects.get("thruster_gain", {})
    n = vehicle.n_thrusters
    return (np.array([float(gains.get(f"g{i}", 1.0)) for i in range(1, n + 1)]),
            float(vehicle.effects.get("reverse_gain", {}).get("r", 1.0)),
            float(vehicle.effects.get("thrust_dead_zone", {}).get("d", 0.0)),
            float(vehicle.effects.get("supply_sag", {}).get("c", 0.0)))


def thrust_maps_identity(gains, reverse: float, dead_zone: float, sag: float) -> bool:
    """Whether the thrust maps of :func:`thrust_map_values` deliver every command as it is."""
    return bool(np.all(gains == 1.0) and reverse == 1.0 and dead_zone == 0.0 and sag == 0.0)


def delivered_limits(vehicle: Vehicle, gains, reverse: float, dead_zone: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """What each thruster delivers at its command limits through the built-in thrust maps (lowest, highest), N."""
    low, high = thrust_limits(vehicle)
    return low * gains * reverse + dead_zone, high * gains - dead_zone


def commands_for_thrusts(delivered, gains, reverse, dead_zone=0.0, sag=0.0):
    """The commands that make the thrusters deliver ``delivered``: the inverse of the built-in
    thrust maps (docs/spec.md section 6; gain g, then reverse gain r, then the dead zone d, then
    the supply's sag c),
    ``t / g`` where ``t >= 0`` and ``t / (g r)`` where ``t < 0``, with ``t = delivered + d sign(delivered)``
    (a thrust the dead zone swallows is asked for by that much more; none stays none), each
    ``delivered`` first multiplied by ``1 + c sum|delivered| / 1000`` (the sag's inverse).

    Numeric (NumPy) or symbolic (CasADi) alike; ``gains`` has one entry per thruster; numeric
    ``delivered`` may hold rows of thrusts (..., n).
    At g = r = 1, d = 0, c = 0 it is the identity.
    """
    import casadi as ca

    if any(isinstance(a, (ca.SX, ca.MX)) for a in (delivered, gains, reverse, dead_zone, sag)):
        delivered = delivered * (1 + sag * ca.sum1(ca.fabs(delivered)) / 1000)
        delivered = delivered + dead_zone * ca.sign(delivered)
        return (delivered + (1 / reverse - 1) * ca.fmin(delivered, 0)) / gains
    delivered = np.asarray(delivered, float)
    if sag:
        delivered = delivered * (1 + float(sag) * np.abs(delivered).sum(axis=-1, keepdims=True) / 1000)
    delivered = delivered + float(dead_zone) * np.sign(delivered)
    # np.where keeps forward thrust finite for r = 0 (a thruster without reverse thrust).
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(delivered < 0, delivered / np.float64(reverse), delivered) / np.asarray(gains, float)


def wrench_to_commands(vehicle: Vehicle, wrench: np.ndarray) -> np.ndarray:
    """Commands (..., n) with which the vehicle's thrusters *deliver* the body wrench (..., 6).

    The allocation of :func:`wrench_to_thrusts` gives the delivered thrusts (for
    ``within_limits``, within what each thruster delivers at its command limits); the
    inverse of the vehicle's built-in thrust maps (:func:`commands_for_thrusts`) turns them
    into commands. Without thrust maps (every gain 1) it is :func:`wrench_to_thrusts`.
    The command limits (``thrusters.limits``) then apply to the result.
    """
    gains, reverse, dead_zone, sag = thrust_map_values(vehicle)
    if thrust_maps_identity(gains, reverse, dead_zone, sag):
        return wrench_to_thrusts(vehicle, wrench)
    # The limits each thruster delivers at are its own; the sag, which couples them, is inverted
    # after the allocation (its commands may then pass the limits, which the caller applies).
    delivered = wrench_to_thrusts(vehicle, wrench, limits=delivered_limits(vehicle, gains, reverse, dead_zone))
    return commands_for_thrusts(delivered, gains, reverse, dead_zone, sag)


def _allocate_within_limits(b: np.ndarray, wrench: np.ndarray, low: np.ndarray, high: np.ndarray,
                            fallback: np.ndarray) -> np.ndarray:
    """min |u|^2 subject to B u = wrench, low <= u <= high; ``fallback`` when infeasible."""
    from scipy.optimize import minimize

    start = np.clip(fallback, low, high)
    result = minimize(lambda u: u @ u, start, jac=lambda u: 2 * u, method="SLSQP",
                      bounds=list(zip(low, high)),
                      constraints=[{"type": "eq", "fun": lambda u: b @ u - wrench, "jac": lambda u: b}],
                      options={"ftol": 1e-15, "maxiter": 200})
    u = np.clip(result.x, low, high)
    # Polish the equality on the thrusters away from their limits (SLSQP meets it to ~1e-10).
    free = (u > low + 1e-9) & (u < high - 1e-9)
    if np.any(free):
        u[free] += np.linalg.lstsq(b[:, free], wrench - b @ u, rcond=None)[0]
    if np.max(np.abs(b @ u - wrench)) > 1e-8 * max(1.0, np.max(np.abs(wrench))) or np.any(u < low - 1e-9) \
            or np.any(u > high + 1e-9):
        return fallback
    return u


def check_thrust_limits(vehicle: Vehicle, thrusts: np.ndarray, what: str = "arc",
                        tolerance: float = 1e-6) -> None:
    """Raise :class:`ScheduleError` naming the row and thruster beyond its limits.

    Parameters
    ----------
    thrusts : array, shape (rows, n)
        Thrusts, one row per arc (or tick).
    what : str
        How a row is called in the message ("arc", "tick").
    """
    thrusts = np.atleast_2d(thrusts)
    for row, values in enumerate(thrusts, start=1):
        for i, value in enumerate(values):
            if value > vehicle.thrust_forward[i] + tolerance:
                raise ScheduleError(
                    f"{what} {row}: thruster {i + 1} asked for {value:.3f} N, beyond its forward "
                    f"limit of {vehicle.thrust_forward[i]:g} N")
            if value < -vehicle.thrust_reverse[i] - tolerance:
                raise ScheduleError(
                    f"{what} {row}: thruster {i + 1} asked for {value:.3f} N, beyond its reverse "
                    f"limit of -{vehicle.thrust_reverse[i]:g} N")


def _voltage_tables(vehicle: Vehicle):
    if not vehicle.thruster_tables:
        raise ThrusterTableError(f"vehicle {vehicle.name} has no voltage-to-thrust tables (thrusters.model); "
                                 "give its runs' inputs as thrust_1.. or the wrench")
    return vehicle.thruster_tables


def volts_to_thrust(vehicle: Vehicle, volts: np.ndarray) -> np.ndarray:
    """Thrust of each thruster for applied voltages (shape (..., n)), by its table.

    Raises
    ------
    ThrusterTableError
        If a voltage lies outside its thruster's table, or the vehicle has no tables.
    """
    return _through_tables(vehicle, volts, "volts", "thrust", "V")


def thrust_to_volts(vehicle: Vehicle, thrust: np.ndarray) -> np.ndarray:
    """Voltage that makes each thruster deliver the given thrust (inverse table).

    Raises
    ------
    ThrusterTableError
        If a thrust lies outside its thruster's table, or the vehicle has no tables.
    """
    return _through_tables(vehicle, thrust, "thrust", "volts", "N")


def _through_tables(vehicle: Vehicle, values, source: str, target: str, unit: str) -> np.ndarray:
    """Each column of ``values`` read through its thruster's table, ``source`` -> ``target``."""
    _voltage_tables(vehicle)
    values = np.asarray(values, float)
    out = np.empty_like(values)
    for i, table in enumerate(vehicle.thruster_tables):
        column, known = values[..., i], getattr(table, source)
        bad = (column < known[0] - 1e-9) | (column > known[-1] + 1e-9)
        if np.any(bad):
            raise ThrusterTableError(f"thruster {i + 1}: {column[bad].flat[0]:g} {unit} is outside its table "
                                     f"({known[0]:g} {unit} .. {known[-1]:g} {unit})")
        out[..., i] = np.interp(column, known, getattr(table, target))
    return out


def single_curve_tables(vehicle: Vehicle) -> bool:
    """Whether the vehicle's command tables are single measured curves (no voltage needed)."""
    return bool(vehicle.command_tables) and all(t.single_curve for t in vehicle.command_tables)


def thrust_to_pwm(vehicle: Vehicle, thrust: np.ndarray, voltage: float | None = None) -> np.ndarray:
    """PWM pulse width (µs) that makes each thruster deliver ``thrust`` (..., n) at a supply
    voltage, by its command table (docs/spec.md section 12); 1500 µs for zero thrust.
    ``voltage`` None: a single measured curve's (see :mod:`odin_ocp.model.command_tables`).

    Raises
    ------
    ThrusterTableError
        The vehicle has no command tables, the voltage lies outside them, or a thrust is
        beyond what a thruster's table gives at that voltage (thruster named).
    """
    if not vehicle.command_tables:
        raise ThrusterTableError(f"vehicle {vehicle.name} has no PWM command tables (thrusters.commands)")
    thrust = np.asarray(thrust, float)
    out = np.empty_like(thrust)
    for i, table in enumerate(vehicle.command_tables):
        column = thrust[..., i]
        for index in np.ndindex(column.shape):
            try:
                out[index + (i,)] = table.pwm_for(voltage, float(column[index]))
            except ThrusterTableError as exc:
                raise ThrusterTableError(f"thruster {i + 1}: {exc}") from None
    return out


def pwm_to_thrust(vehicle: Vehicle, pwm: np.ndarray, voltage: float | None = None) -> np.ndarray:
    """Thrust (N) of each thruster for PWM pulse widths (..., n) at a supply voltage
    (None: a single measured curve's)."""
    if not vehicle.command_tables:
        raise ThrusterTableError(f"vehicle {vehicle.name} has no PWM command tables (thrusters.commands)")
    pwm = np.asarray(pwm, float)
    return np.stack([table.thrust_at(voltage, pwm[..., i]) for i, table in enumerate(vehicle.command_tables)],
                    axis=-1)


__all__ = [
    "WRENCH_NAMES", "THRUST_NAMES", "VOLT_NAMES", "PWM_NAMES", "thrust_names", "volt_names", "pwm_names",
    "n_thrusters", "configuration_rank", "allocation_matrix",
    "allocation_pseudoinverse", "thrust_limits", "thrusts_to_wrench", "wrench_to_thrusts",
    "thrust_map_values", "thrust_maps_identity", "delivered_limits", "commands_for_thrusts", "wrench_to_commands",
    "thruster_groups",
    "check_thrust_limits", "single_curve_tables", "volts_to_thrust", "thrust_to_volts", "thrust_to_pwm", "pwm_to_thrust",
    "ScheduleError",
]
