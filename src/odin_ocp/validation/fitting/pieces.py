"""One evaluation of many runs' residuals, its runs simulated in two processes.

A diagnosis of sixteen logged runs spends most of its time simulating them (with their
sensitivities), one after another, while the machine's second core waits. A run's
simulation depends on nothing but the parameters and its own start, so the runs are
dealt to this process and to a forked one that stays for every later evaluation
(:class:`~odin_ocp.common.forked.ForkedServer`: it holds the prepared runs and compiled
functions from the fork, and only parameters, predictions and Jacobian columns travel).
Each run is simulated by the same code on the same inputs either way, so the residuals
and Jacobians are the same, bit for bit. Evaluations too small to gain stay here.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ...model.dynamics import OdinModel
from .parameters import ATTITUDE_NUISANCE
from .sensitivities import PreparedRun, predict
from ..runs.run_file import POSE_CHANNELS

#: Estimated cost (grid steps, a direction of sensitivities counting 1/12 of a step) below
#: which an evaluation is not split: about 30 ms, less than a round trip gains.
SPLIT_WORK = 10_000


def balanced_halves(work: Sequence[float]) -> tuple[list[int], list[int]]:
    """Indices of ``work`` dealt to two groups of nearly equal sums (largest first, to the lighter).

    Returns
    -------
    here, there : list of int
        Each in increasing order; ``here`` takes the largest item.
    """
    groups: tuple[list[int], list[int]] = ([], [])
    loads = [0.0, 0.0]
    for i in sorted(range(len(work)), key=lambda i: (-work[i], i)):
        k = 0 if loads[0] <= loads[1] else 1
        groups[k].append(i)
        loads[k] += work[i]
    return sorted(groups[0]), sorted(groups[1])


def simulate_piece(model: OdinModel, pr: PreparedRun, p: np.ndarray, pose0: np.ndarray,
                   effect_names: Sequence[str], own: Sequence[tuple[int, str]], jac: np.ndarray | None):
    """One run (``pr``) simulated at ``p`` from ``pose0``: its poses and weighted residuals.

    Given ``jac`` (the run's rows of a Jacobian), its columns are filled in place: the
    first ``len(effect_names)`` with the effects' sensitivities, and column ``c`` of each
    ``(c, channel)`` of ``own`` (the run's nuisance parameters, ``initial.<channel>``).
    """
    n_eff = len(effect_names)
    directions: list[tuple[str, int]] = []
    attitude: list[str] = []
    if jac is not None:
        directions = [("p", model.index[n]) for n in effect_names]
        attitude = [c for c in ATTITUDE_NUISANCE if c in pr.channels]
        directions += [("pose", POSE_CHANNELS.index(c)) for c in attitude]
    pose, sens = predict(model, pr, p, pose0, directions)
    residual = pr.difference(pose[pr.cols, pr.rows]) / pr.sigma
    if jac is not None:
        weighted = sens
        weighted /= pr.sigma[:, None]  # in place: a long run's sensitivities are hundreds of MB
        jac[:, :n_eff] = weighted[:, :n_eff]
        for column, channel in own:
            if channel in attitude:
                jac[:, column] = weighted[:, n_eff + attitude.index(channel)]
            else:
                jac[:, column] = (pr.rows == POSE_CHANNELS.index(channel)) / pr.sigma
    return pose, residual


class SplitEvaluator:
    """The runs of one set of prepared runs simulated half here, half in a forked process.

    Parameters
    ----------
    model : OdinModel
    prepared : sequence of PreparedRun
        The runs, fixed from here on (the child keeps its copy of them).
    """

    def __init__(self, model: OdinModel, prepared: Sequence[PreparedRun]):
        from ...common.forked import ForkedServer

        self.model, self.prepared = model, list(prepared)
        self.here, self.there = balanced_halves([len(pr.grid.steps) for pr in self.prepared])
        self.server = ForkedServer(self._serve, what="run simulations") if self.there else None

    @property
    def forked(self) -> bool:
        return self.server is not None and self.server.forked

    def close(self) -> None:
        if self.server is not None:
            self.server.close()

    def _serve(self, request):
        """In the child: the poses, residuals and compact Jacobian blocks of the runs ``there``."""
        p, poses0, effect_names, owns, jacobian = request
        out = []
        for r, own in zip(self.there, owns):
            pr = self.prepared[r]
            local = [(len(effect_names) + k, channel) for k, (_, channel) in enumerate(own)]
            block = np.zeros((pr.n_residuals, len(effect_names) + len(own)), order="F") if jacobian else None
            pose, residual = simulate_piece(self.model, pr, p, poses0[r], effect_names, local, block)
            out.append((pose, residual, block))
        return out

    def evaluate(self, p: np.ndarray, poses0: Sequence[np.ndarray], effect_names: Sequence[str],
                 owns: Sequence[Sequence[tuple[int, str]]], full: np.ndarray | None,
                 offsets: np.ndarray) -> tuple[list, list]:
        """Every run's poses and residuals, and with ``full`` its Jacobian rows filled (``offsets``:
        each run's first row); ``owns``: each run's nuisance columns (see :func:`simulate_piece`)."""
        n = len(self.prepared)
        poses, residuals = [None] * n, [None] * n
        request = (p, poses0, effect_names, [owns[r] for r in self.there], full is not None)
        answers = None
        try:
            self.server.send(request)
        except RuntimeError:  # the child died (its memory taken back): its runs here, one process from now on
            answers = self._serve(request)
        try:
            for r in self.here:
                block = full[offsets[r]:offsets[r + 1]] if full is not None else None
                poses[r], residuals[r] = simulate_piece(self.model, self.prepared[r], p, poses0[r], effect_names,
                                                        owns[r], block)
        except BaseException:
            self.server.close()
            raise
        if answers is None:
            try:
                answers = self.server.receive()
            except RuntimeError:  # died while it worked: as above
                answers = self._serve(request)
        n_eff = len(effect_names)
        for r, (pose, residual, block) in zip(self.there, answers):
            poses[r], residuals[r] = pose, residual
            if full is not None:
                rows = slice(offsets[r], offsets[r + 1])
                full[rows, :n_eff] = block[:, :n_eff]
                for k, (column, _) in enumerate(owns[r]):
                    full[rows, column] = block[:, n_eff + k]
        return poses, residuals


def estimated_work(prepared: Sequence[PreparedRun], directions: int) -> float:
    """The cost :data:`SPLIT_WORK` is measured in, of one evaluation with ``directions`` sensitivities."""
    return sum(len(pr.grid.steps) for pr in prepared) * (1.0 + directions / 12.0)
