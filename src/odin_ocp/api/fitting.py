"""The result of :func:`odin_ocp.fit`: fitted values, their errors and covariance, the fitted vehicle."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..model.vehicle import Vehicle
from ..validation.fitting.result import Fit


@dataclass
class FitResult:
    """Effects and vehicle parameters fitted to runs (what ``odin-ocp fit`` prints and writes).

    Attributes
    ----------
    fit, nominal : Fit
        The model with the supported effects, and the nominal model, over the same runs.
    vehicle : Vehicle
        The fitted vehicle (``fitted_vehicle.yaml``): ``vehicle.save(path)`` writes it.
    order : list of str
        The order the effects were added in.
    unsupported : dict
        Effect left out -> the BIC drop it brought (under 10).
    grey : list of str
        Vehicle parameters fitted (grey box), written into the vehicle's own fields.
    settings : FitSettings
        Units, neutral values and plausibility of the fitted parameters.
    estimation, validation : list of dict
        Free runs of the fitted runs and of the runs left out (docs/spec.md section 7).
    warnings : list of str
        The warnings (inputs beyond the vehicle's limits, pauses, values that are not physics,
        effects the runs do not support), each also issued as an ``OdinWarning``.
    sensor_notes : list of str
        Channels the sensor checks distrust and leave out (the command's ``sensor check:`` lines).
    runs : list of str
        The runs fitted.
    """

    fit: Fit
    nominal: Fit
    vehicle: Vehicle
    order: list[str]
    unsupported: dict[str, float]
    grey: list[str]
    settings: object
    estimation: list[dict] = field(default_factory=list)
    validation: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    sensor_notes: list[str] = field(default_factory=list)
    runs: list[str] = field(default_factory=list)

    @property
    def params(self) -> dict[str, dict[str, float]]:
        """Effect -> {parameter: fitted value} (docs/spec.md section 6 units)."""
        return self.fit.params

    @property
    def stderr(self) -> dict[str, dict[str, float]]:
        """Effect -> {parameter: standard error}."""
        return self.fit.stderr

    @property
    def covariance(self) -> np.ndarray | None:
        """Covariance of every fitted parameter, in the order of :attr:`fitted_names` (nuisance included)."""
        return self.fit.covariance

    @property
    def fitted_names(self) -> list[str]:
        """Names of the rows of :attr:`covariance` (``run:initial.x`` for a run's fitted start)."""
        return self.fit.fitted_names

    def values(self) -> dict[str, float]:
        """Fitted values by full name (``current.cx``, ``drag.linear.roll``)."""
        return self.fit.values()

    def summary(self) -> str:
        """What ``odin-ocp fit`` prints on stdout (before the file it wrote)."""
        from ..validation.diagnosis.free_run import table_lines
        from ..validation.diagnosis.verdict import describe_effect

        fit, settings, lines = self.fit, self.settings, []
        for effect in fit.effects:
            values = ", ".join(f"{p} = {v:.4g} +- {fit.stderr[effect][p]:.2g}" for p, v in fit.params[effect].items())
            lines.append(f"{effect}: {values}")
            if fit.dropped.get(effect):
                lines.append(f"  not determined by these runs (kept as they were): {', '.join(fit.dropped[effect])}")
            units = {short: settings.unit(settings.full_name(effect, short)) for short in fit.params[effect]}
            if effect in self.grey:
                lines.append(f"  (the vehicle file has {settings.neutral(effect):.4g} {units['value']}; "
                             f"written into its own field)")
                continue
            lines.append(f"  = {describe_effect(effect, fit.params[effect], fit.stderr[effect], units)}")
        left_out = [name for name in fit.dropped if name not in fit.effects]
        if left_out:
            lines.append(f"not determined by these runs (kept at the vehicle's values): {', '.join(left_out)}")
        # Runs without position (a real vehicle's rates and depth) have no position RMSE to give.
        change = (f"position RMSE {self.nominal.position_rmse:.3f} m -> {fit.position_rmse:.3f} m; "
                  if np.isfinite(self.nominal.position_rmse) and np.isfinite(fit.position_rmse) else "")
        lines.append(f"{change}BIC {self.nominal.bic:.1f} -> {fit.bic:.1f}; effects added in the order "
                     f"{', '.join(self.order)}")
        if self.estimation:
            lines += table_lines(self.estimation, "free runs of the fitted runs (nominal -> fitted):")
        if self.validation:
            lines += table_lines(self.validation, "validation runs left out of the fit (nominal -> fitted):")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """The fit as JSON: values, standard errors, BIC and RMSE before and after, free runs, warnings."""
        from ..common.fileio import plain_data

        return plain_data({
            "runs": self.runs, "effects": list(self.fit.effects), "order": self.order,
            "params": self.fit.params, "stderr": self.fit.stderr, "values": self.values(),
            "fitted_names": self.fit.fitted_names,
            "covariance": self.fit.covariance.tolist() if self.fit.covariance is not None else None,
            "bic": {"nominal": self.nominal.bic, "fitted": self.fit.bic},
            "rmse": {"nominal": self.nominal.rmse, "fitted": self.fit.rmse},
            "unsupported": self.unsupported, "estimation": self.estimation, "validation": self.validation,
            "warnings": self.warnings}, json_safe=True)

    def to_pandas(self):
        """A pandas.DataFrame, one row per fitted parameter: effect, parameter, value, stderr, unit."""
        from ..common.series import data_frame

        settings = self.settings
        rows = [{"effect": effect, "parameter": short, "name": settings.full_name(effect, short), "value": value,
                 "stderr": self.fit.stderr[effect][short], "unit": settings.unit(settings.full_name(effect, short))}
                for effect in self.fit.effects for short, value in self.fit.params[effect].items()]
        return data_frame(rows)

    def plot(self, ax=None):
        """RMSE per channel of the nominal and the fitted model, as bars (on ``ax``); returns the figure.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Default: a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..common.plots import axes_of
        from ..validation.runs.columns import MEASURED_CHANNELS

        fig, ax = axes_of(ax)
        names = [c for c in MEASURED_CHANNELS if c in self.fit.rmse]
        x = np.arange(len(names))
        for offset, (label, fit) in zip((-0.2, 0.2), (("nominal", self.nominal), ("fitted", self.fit))):
            ax.bar(x + offset, [fit.rmse[c] for c in names], 0.4, label=label)
        ax.set_xticks(x, names)
        ax.set(ylabel="RMSE (m, deg, m/s, deg/s)", yscale="log", title=f"fit of {', '.join(self.order)}")
        ax.legend()
        return fig

    def save(self, path, directory=None) -> Path:
        """Write the fitted vehicle file (``fitted_vehicle.yaml``); ``directory`` as :meth:`Vehicle.save`."""
        return self.vehicle.save(path, directory=directory)
