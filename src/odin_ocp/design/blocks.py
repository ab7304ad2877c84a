"""Exact NLP derivatives assembled from compiled per-interval blocks.

Both transcriptions are chains of one interval function
``interval(x, v, h, p) -> (x_end, held, effort)``
(:meth:`odin_ocp.design.direct.parameterisation.Parameterisation.interval_function`): block ``k``
adds the gap ``x_next_k - x_end(z_k)`` and the held-wrench rows ``held(z_k)`` to the
constraints, where ``z_k = (x, v, h)`` are its local inputs. Each local input is one
decision variable times a scale (``h = T / N`` in the direct transcription,
``h = d_a / segments`` on an arc of the switching-time schedule), or a constant (a control at
its bound). So the constraint Jacobian and the Lagrangian Hessian are sums of two small
dense blocks per interval (12 x 21 and 21 x 21 for 6 DOF). Those two block functions are
generated as C, compiled once (cached on disk, :mod:`odin_ocp.common.compiled`) and mapped
over the intervals; a constant sparse matrix scatters their nonzeros into Ipopt's sparse
Jacobian and upper-triangular Hessian.

The blocks depend on the interval function alone, so its serialisation names the cached
library: every problem, N and schedule with the same interval function shares it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

#: Name of the cached library of direct/schedule blocks.
BLOCK_TAG = "odin_direct_blocks"


@dataclass(frozen=True)
class BlockLayout:
    """Where every interval's local inputs and constraint rows sit in the NLP.

    Attributes
    ----------
    columns : numpy.ndarray (n_blocks, n_local) of int
        Decision variable of each local input ``(x, v, h)``, -1 for a constant input.
    divisors : numpy.ndarray (n_blocks, n_local)
        ``local = w[column] / divisor`` (constant inputs: ignored); ``h = T / N`` is
        computed as a division, as the NLP's own constraint function computes it.
    constants : numpy.ndarray (n_blocks, n_local)
        Value of each constant input (ignored where ``columns`` >= 0).
    next_state : numpy.ndarray (n_blocks, nx) of int
        Decision variables of the state each gap closes on.
    rows : numpy.ndarray (n_blocks, nx + nh) of int
        Constraint rows of the gap and of the held rows, -1 for held rows left out (the
        same control repeated on another arc).
    n_variables, n_constraints : int
    """

    columns: np.ndarray
    divisors: np.ndarray
    constants: np.ndarray
    next_state: np.ndarray
    rows: np.ndarray
    n_variables: int
    n_constraints: int

    @property
    def n_blocks(self) -> int:
        return self.columns.shape[0]

    @property
    def scales(self) -> np.ndarray:
        """d local / d w[column] of every local input."""
        return 1.0 / self.divisors


def block_functions(interval: ca.Function, energy: bool, names) -> list[ca.Function]:
    """Per-interval SX blocks: Jacobian of the residual, upper triangle of the Lagrangian Hessian."""
    nx, nv = interval.size1_in(0), interval.size1_in(1)
    xk, vk, hk = ca.SX.sym("x", nx), ca.SX.sym("v", nv), ca.SX.sym("h")
    p = ca.SX.sym("p", interval.size1_in(3))
    end, held, effort = interval(xk, vk, hk, p)
    z = ca.vertcat(xk, vk, hk)
    residual = ca.vertcat(-end, held)          # g_k = residual_k + (x_next; 0)
    lam = ca.SX.sym("lam", residual.numel())
    lam_f = ca.SX.sym("lam_f")
    jac = ca.jacobian(residual, z)
    lagrangian = ca.dot(lam, residual) + (lam_f * effort if energy else 0)
    hess = ca.triu(ca.hessian(lagrangian, z)[0])
    return [ca.Function(names[0], [xk, vk, hk, p], [jac]),
            ca.Function(names[1], [xk, vk, hk, p, lam_f, lam], [hess])]


class CompiledBlocks:
    """The two compiled block functions of one interval function (loaded or compiled once).

    Attributes
    ----------
    jacobian, hessian : casadi.Function
    seconds : float
        Time spent loading or compiling.
    cold : bool
        True when this process had to compile them (nothing cached).
    library : pathlib.Path or None
        The cached library used (None when compiled in this process or not compiled).
    """

    def __init__(self, interval: ca.Function, energy: bool):
        import time

        from ..common import compiled as _compiled

        started = time.perf_counter()
        names = [f"{BLOCK_TAG}_jac", f"{BLOCK_TAG}_hess"]
        # The blocks follow from the interval function alone: its serialisation is a cache
        # key that costs nothing to compute (building the blocks to hash their C source
        # would cost as much as a whole warm solve).
        key = "|".join([interval.serialize(), str(energy), "v3"])
        # Two builds of the same C source: -O0 compiles in ~2 s (6 DOF) and is used at once
        # when nothing is cached; -O3 -march=native (blocks 2.6x faster than -O0, ~16 s to
        # compile) is built meanwhile by a detached low-priority gcc and used by later
        # processes. No fused multiply-add: FMA rounding moves values that are exactly zero
        # (rest states) off the kink of the quadratic drag v|v| and changes the Hessian there.
        fast = (*_compiled.FLAGS, "-ffp-contract=off")
        quick = ("-O0", "-ffp-contract=off")
        library = _compiled.cached_library(BLOCK_TAG, key, fast) or _compiled.cached_library(BLOCK_TAG, key, quick)
        self.cold = library is None and _compiled.compiling_enabled()
        self.library = library
        if library is not None:
            self.jacobian, self.hessian = _compiled.load(library, names)
        else:
            self.jacobian, self.hessian = _compiled.compile_functions(
                block_functions(interval, energy, names), BLOCK_TAG, key=key, flags=quick,
                background_flags=fast)
        self.seconds = time.perf_counter() - started


def assemble(blocks: CompiledBlocks, layout: BlockLayout, g: ca.Function, n_params: int,
             parallel=("serial",)) -> tuple[ca.Function, ca.Function]:
    """Ipopt's ``jac_g`` and ``hess_lag`` callbacks from the blocks mapped over ``layout``.

    Parameters
    ----------
    blocks : CompiledBlocks
    layout : BlockLayout
    g : casadi.Function
        ``g(x, p)``: the NLP's constraint function (its values are returned with the Jacobian).
    n_params : int
    parallel : tuple
        ``map`` evaluation mode of the blocks.
    """
    n = layout.n_blocks
    n_local = layout.columns.shape[1]
    nx = layout.next_state.shape[1]
    jac_sparsity, hess_sparsity = blocks.jacobian.sparsity_out(0), blocks.hessian.sparsity_out(0)
    cols, scales = layout.columns, layout.scales

    # Jacobian: every block entry (row jr, local input jc) lands on (rows[k, jr], cols[k, jc]),
    # scaled; then the identity on each gap's next state (one shared source of ones).
    jr, jc = map(np.array, jac_sparsity.get_triplet())
    nnz_j = jac_sparsity.nnz()
    g_rows, g_cols = layout.rows[:, jr], cols[:, jc]
    keep = ((g_rows >= 0) & (g_cols >= 0)).ravel()
    sources = np.arange(n * nnz_j)[keep]
    rows = np.concatenate([g_rows.ravel()[keep], layout.rows[:, :nx].ravel()])
    columns = np.concatenate([g_cols.ravel()[keep], layout.next_state.ravel()])
    sources = np.concatenate([sources, n * nnz_j + np.tile(np.arange(nx), n)])
    scale = np.concatenate([scales[:, jc].ravel()[keep], np.ones(n * nx)])
    jac_pattern, jac_sum = _scatter(rows, columns, layout.n_constraints, layout.n_variables,
                                    sources, n * nnz_j + nx, scale)

    # Hessian: local upper-triangle entry (hr, hc) -> global (c1, c2), swapped into the upper
    # triangle; two local inputs on one variable meet on its diagonal twice.
    hr, hc = map(np.array, hess_sparsity.get_triplet())
    nnz_h = hess_sparsity.nnz()
    c1, c2 = cols[:, hr], cols[:, hc]
    keep = ((c1 >= 0) & (c2 >= 0)).ravel()
    weight = (scales[:, hr] * scales[:, hc] * np.where((c1 == c2) & (hr != hc), 2.0, 1.0)).ravel()[keep]
    c1, c2 = c1.ravel()[keep], c2.ravel()[keep]
    hess_pattern, hess_sum = _scatter(np.minimum(c1, c2), np.maximum(c1, c2), layout.n_variables,
                                      layout.n_variables, np.arange(n * nnz_h)[keep], n * nnz_h, weight)

    w, ps = ca.MX.sym("x", layout.n_variables), ca.MX.sym("p", n_params)
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", layout.n_constraints)
    local = local_inputs(layout, w)
    x, v, h = local[:nx, :], local[nx:n_local - 1, :], local[n_local - 1, :]
    values = g(w, ps)
    jac_blocks = _nonzeros(blocks.jacobian.map(n, *parallel)(x, v, h, ps))
    jac_nz = ca.mtimes(jac_sum, ca.vertcat(jac_blocks, ca.DM.ones(nx)))
    jac_g = ca.Function("nlp_jac_g", [w, ps], [values, ca.MX(jac_pattern, jac_nz)], ["x", "p"], ["g", "jac_g_x"])
    # Multipliers of every block's rows (rows left out get 0: the appended last entry).
    padded = ca.vertcat(lg, 0)
    row_index = np.where(layout.rows >= 0, layout.rows, layout.n_constraints)
    lams = ca.reshape(padded[row_index.ravel().tolist()], row_index.shape[1], n)
    hess_blocks = _nonzeros(blocks.hessian.map(n, *parallel)(x, v, h, ps, lf, lams))
    hess_nz = ca.mtimes(hess_sum, hess_blocks)
    hess_lag = ca.Function("nlp_hess_l", [w, ps, lf, lg], [ca.MX(hess_pattern, hess_nz)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    return jac_g, hess_lag


def local_inputs(layout: BlockLayout, w: ca.MX) -> ca.MX:
    """The local inputs (n_local, n_blocks) of every block as one MX: picks of ``w`` divided by
    their divisors, plus constants."""
    cols = layout.columns.ravel()         # block after block (CasADi reshapes column-major)
    picked = np.flatnonzero(cols >= 0)
    select = _sparse_dm(picked, cols[picked], np.ones(len(picked)), cols.size, layout.n_variables)
    constants = np.where(cols >= 0, 0.0, layout.constants.ravel())
    flat = ca.mtimes(select, w)
    divisors = np.where(cols >= 0, layout.divisors.ravel(), 1.0)
    if np.any(divisors != 1):
        flat = flat / ca.DM(divisors)
    if np.any(constants != 0):
        flat = flat + ca.DM(constants)
    return ca.reshape(flat, layout.columns.shape[1], layout.n_blocks)


def _scatter(rows, cols, n_rows, n_cols, sources, n_sources, scale):
    """Global sparse pattern of the entries (rows, cols) and the sparse matrix that sums
    ``scale * source value`` of every entry into the pattern's (column-major) nonzeros."""
    keys, position = np.unique(np.asarray(cols) * n_rows + np.asarray(rows), return_inverse=True)
    pattern = ca.Sparsity.triplet(n_rows, n_cols, (keys % n_rows).tolist(), (keys // n_rows).tolist())
    summing = _sparse_dm(position, np.asarray(sources), np.broadcast_to(np.asarray(scale, float), position.shape),
                         len(keys), n_sources)
    return pattern, summing


def _sparse_dm(rows, cols, values, n_rows: int, n_cols: int) -> ca.DM:
    """A sparse DM from triplets, duplicates summed (scipy.sparse's coo -> csc, without
    importing scipy into every solve)."""
    keys, slot = np.unique(np.asarray(cols, np.int64) * n_rows + np.asarray(rows, np.int64), return_inverse=True)
    data = np.bincount(slot.ravel(), weights=np.asarray(values, float).ravel(), minlength=len(keys))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(keys // n_rows, minlength=n_cols))])
    return ca.DM(ca.Sparsity(n_rows, n_cols, indptr.tolist(), (keys % n_rows).tolist()), data)


def _nonzeros(matrix: ca.MX) -> ca.MX:
    """The nonzeros of a sparse MX as a dense column (no copy)."""
    return ca.sparsity_cast(matrix, ca.Sparsity.dense(matrix.nnz(), 1))


__all__ = ["BlockLayout", "CompiledBlocks", "assemble", "block_functions", "local_inputs", "BLOCK_TAG"]
