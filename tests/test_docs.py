"""The numbers the docs quote are the program's (issue 22 item 20).

Each check runs a documented command, parses the quoted numbers out of the markdown and the
program's numbers out of its output, and compares them at the digits the docs print. Nothing
here holds an expected value: when the program changes (e.g. the diagnosis's fits), a failure
says which file quotes what and what the program gives, and the doc is realigned from that.
Places checked carry ``<!-- checked: tests/test_docs.py ... -->`` in the markdown where a
table is compared row by row. The demo-based checks (the tutorial's steps 3-4) are slow;
the solve, export and example-file checks run by default.

Times are not checked here: the docs say what a command prints about its time, not how
long it takes (:func:`test_docs_quote_no_wall_times`).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from odin_ocp.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _doc(name: str) -> str:
    return (ROOT / name).read_text()


def _quoted(name: str, pattern: str) -> tuple[str, ...]:
    """The groups of ``pattern`` in doc ``name`` (whitespace in the doc may wrap lines)."""
    match = re.search(pattern.replace(" ", r"\s+"), _doc(name))
    assert match, f"{name}: the text the test reads is gone ({pattern!r}); realign the test with the doc"
    return match.groups()


def _same(name: str, quoted: str, value: float, what: str) -> None:
    """``quoted`` (as the doc prints it) is ``value`` rounded to the quoted digits."""
    digits = len(quoted.split(".")[1]) if "." in quoted else 0
    printed = f"{value:.{digits}f}"
    if printed in ("-0", "-0." + "0" * digits):
        printed = printed[1:]
    assert quoted.lstrip("-") == printed.lstrip("-") and (quoted.startswith("-") == printed.startswith("-")
                                                          or float(printed) == 0.0), \
        f"{name}: {what} quoted as {quoted}, the program gives {printed}"


def _schedule(directory: Path) -> list[float]:
    return [arc["duration"] for arc in yaml.safe_load((directory / "schedule.yaml").read_text())["arcs"]]


# ------------------------------------------------------------------ fast: solve, export, examples
@pytest.fixture(scope="module")
def surge(tmp_path_factory):
    """The tutorial's step 1, as written there."""
    out = tmp_path_factory.mktemp("docs") / "surge"
    assert main(["solve", str(ROOT / "problems" / "surge_pure_4m.yaml"), "--out", str(out), "--no-figures"]) == 0
    assert main(["export", str(out / "schedule.yaml"), "--out", str(out)]) == 0
    return out


def test_tutorial_step_1_quotes_the_surge_schedule(surge):
    push, brake, total = _quoted("docs/tutorial.md", r"full forward thrust for ([\d.]+) s, full reverse for "
                                                     r"([\d.]+) s, T = ([\d.]+) s")
    durations = _schedule(surge)
    assert len(durations) == 2
    _same("docs/tutorial.md", push, durations[0], "the push")
    _same("docs/tutorial.md", brake, durations[1], "the brake")
    _same("docs/tutorial.md", total, sum(durations), "T")


def test_export_md_quotes_the_tick_offset(surge, tmp_path):
    offset, switch = _quoted("docs/export.md", r"\(([\d.]+) s for the surge_pure_4m schedule at 10 Hz, "
                                               r"whose switch at ([\d.]+) s")
    assert main(["export", str(surge / "schedule.yaml"), "--rate", "10", "--out", str(tmp_path)]) == 0
    header = (tmp_path / "export.csv").read_text()
    measured = float(re.search(r"# max_boundary_offset: ([\d.e-]+) s", header).group(1))
    _same("docs/export.md", offset, measured, "max_boundary_offset")
    _same("docs/export.md", switch, _schedule(surge)[0], "the switch")


def test_vehicle_md_quotes_the_bluerov2_surge(tmp_path):
    total, switch = _quoted("docs/vehicle.md", r"`solve`: T = ([\d.]+) s, switch at ([\d.]+) s")
    out = tmp_path / "bluerov2"
    assert main(["solve", str(ROOT / "problems" / "bluerov2_surge_pure_4m.yaml"), "--out", str(out),
                 "--no-figures"]) == 0
    durations = _schedule(out)
    _same("docs/vehicle.md", total, sum(durations), "T")
    _same("docs/vehicle.md", switch, durations[0], "the switch")


def test_readme_example_commands_run_outside_the_clone(tmp_path, monkeypatch, capsys):
    """The README's example, literally, from a directory that holds nothing."""
    line = next(l.strip() for l in _doc("README.md").splitlines() if l.strip().startswith("odin-ocp examples"))
    monkeypatch.chdir(tmp_path)
    for command in line.split("&&"):
        words = command.split()
        assert words[0] == "odin-ocp"
        assert main(words[1:] + (["--no-figures"] if words[1] == "solve" else [])) == 0, command
    printed = capsys.readouterr().out
    (total,) = _quoted("docs/tutorial.md", r"full reverse for [\d.]+ s, T = ([\d.]+) s")
    schedule_time = float(re.search(r"schedule: T = ([\d.]+) s", printed).group(1))
    _same("docs/tutorial.md", total, schedule_time, "T (the README's example solve)")


def test_import_md_listing_is_the_programs(shared_data, tmp_path, monkeypatch, capsys):
    """docs/import.md's listing of yaw_2 (it showed 5,271 rows over 23.088 s; issue 27 item 27)."""
    text = _doc("docs/import.md")
    command = "$ odin-ocp import yaw_2_2016-04-18-13-46-47.bag --map problems/bluerov_2016_map.yaml --out runs/yaw_2"
    assert command in text, "docs/import.md: the yaw_2 listing is gone; realign the test with the doc"
    quoted = []
    for line in text.split(command, 1)[1].splitlines()[1:]:
        if not line.startswith("    "):
            break
        quoted.append(line[4:].rstrip())
    monkeypatch.chdir(tmp_path)
    assert main(["import", str(shared_data / "bluerov-2016" / "yaw_2_2016-04-18-13-46-47.bag"), "--map",
                 str(BLUEROV_MAP), "--out", "runs/yaw_2"]) == 0
    captured = capsys.readouterr()
    printed = [line.rstrip() for line in (captured.out + captured.err).splitlines()]
    printed = [line.replace(BLUEROV_MAP.name, "bluerov_2016_map.yaml") for line in printed]
    missing = [line for line in quoted if line.strip() != "..." and line not in printed]
    assert not missing, f"docs/import.md quotes lines the program does not print: {missing}; it prints {printed}"
    elided = [line for line in printed if line not in quoted]
    assert all(re.match(r"  pwm_[2-5] ", line) for line in elided), f"docs/import.md leaves out {elided}"


@pytest.mark.parametrize("command", ["compare", "calibrate"])
def test_help_says_a_run_brings_its_vehicle(command, capsys):
    """The --vehicle default of a command reading a run is the vehicle the run records
    (docs/spec.md section 5); the help said "the shipped ODIN" (issue 27 item 27)."""
    assert main([command, "--help"]) == 0
    help_text = " ".join(capsys.readouterr().out.split())
    assert re.search(r"--vehicle FILE [^-]*default: (for a run, )?the vehicle (the run|it) records", help_text), help_text
    spec = " ".join(_doc("docs/spec.md").split())
    assert re.search(rf"`{command}`[^.]*use that vehicle when `--vehicle` is not given", spec)


def test_docs_quote_no_wall_times():
    """How long a command takes depends on the machine: no doc may promise it in seconds."""
    promise = re.compile(r"(takes|in) about \d+(\.\d+)? s\b|about (half )?a minute|about \d+ minutes")
    found = [f"{path.relative_to(ROOT)}:{n}" for path in [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]
             for n, line in enumerate(path.read_text().splitlines(), start=1) if promise.search(line)]
    assert not found, f"wall-time promises: {found}"


# ------------------------------------------------------------------ slow: the demo (tutorial steps 3-4)
@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("docs") / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    return out


_CANDIDATE = re.compile(r"^  (\w+)\s+BIC\s+(-?[\d.]+)\s+pos RMSE\s+([\d.]+) m\s+(SIGNIFICANT|not significant)"
                        r"\s+\[BIC drop (-?[\d.]+)")


@pytest.mark.slow
def test_tutorial_candidate_table_is_the_diagnosis(demo):
    verdict = (demo / "diagnosis" / "verdict.txt").read_text()
    program = [m.groups() for m in map(_CANDIDATE.match, verdict.splitlines()) if m]
    implausible = {line.split()[0] for line, nxt in zip(verdict.splitlines(), verdict.splitlines()[1:])
                   if _CANDIDATE.match(line) and nxt.strip().startswith("IMPLAUSIBLE")}
    text = _doc("docs/tutorial.md")
    table = text.split("<!-- checked: tests/test_docs.py compares every row with diagnosis/verdict.txt -->")[1]
    lines = table.strip().splitlines()
    block = lines[:next((i for i, line in enumerate(lines) if not line.startswith("|")), len(lines))]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in block[2:]]
    assert [r[0] for r in rows] == [p[0] for p in program], "docs/tutorial.md: candidates or their order"
    for row, (name, bic, rmse, significant, _) in zip(rows, program):
        _same("docs/tutorial.md", row[1], float(bic), f"{name}'s BIC")
        _same("docs/tutorial.md", row[2].removesuffix(" m"), float(rmse), f"{name}'s position RMSE")
        assert row[3].startswith("yes") == (significant == "SIGNIFICANT"), f"docs/tutorial.md: {name} significant"
        assert ("implausible" in row[3]) == (name in implausible), f"docs/tutorial.md: {name} implausible"
    (nominal,) = _quoted("docs/tutorial.md", r"\(nominal model: BIC ([\d.]+),")
    name, bic, _, _, drop = program[0]
    _same("docs/tutorial.md", nominal, float(bic) + float(drop), "the nominal BIC")


@pytest.mark.slow
def test_tutorial_steps_and_verdict_are_the_diagnosis(demo):
    verdict = (demo / "diagnosis" / "verdict.txt").read_text()
    baseline = re.search(r"baseline \(nominal model\): position RMSE ([\d.]+) m; x ([\d.]+) m", verdict).groups()
    steps = dict((m.group(1), m.groups()[1:]) for m in
                 re.finditer(r"^\s+\d+\. \+ (\w+)\s+position RMSE ([\d.]+) m; x ([\d.]+) m", verdict, re.M))
    for label, (position, x) in [("nominal", baseline), *[(f"+ {k}", v) for k, v in steps.items()]]:
        escaped = label.replace("+", "\\+")
        quoted = _quoted("docs/tutorial.md", rf"\| {escaped} \| ([\d.]+) m \| ([\d.]+) m")
        _same("docs/tutorial.md", quoted[0], float(position), f"step '{label}' position RMSE")
        _same("docs/tutorial.md", quoted[1], float(x), f"step '{label}' x RMSE")
    lines = _doc("docs/tutorial.md").splitlines()
    start = lines.index("The verdict (`diagnosis/verdict.txt`):") + 1
    quote = []
    for line in lines[start:]:
        if line.startswith(">"):
            quote.append(line.lstrip(">").strip())
        elif quote:
            break
    # The headline, then the verdict's first paragraph.
    headline, paragraph = verdict.split("\n\n")[:2]
    assert " ".join(" ".join(quote).split()) == " ".join(f"{headline} {paragraph}".split()), \
        "docs/tutorial.md: the verdict quote"


# ------------------------------------------------------------------ the 2016 BlueROV runs (tutorial chapter 3)
BLUEROV_MAP = ROOT / "problems" / "bluerov_2016_map.yaml"


@pytest.fixture(scope="module")
def bluerov_runs(shared_data, tmp_path_factory):
    """The tutorial's chapter 3 step 1, as written there: every bag imported with the map."""
    out = tmp_path_factory.mktemp("bluerov_2016")
    runs = {}
    for bag in sorted((shared_data / "bluerov-2016").glob("*.bag")):
        name = bag.stem.split("_2016-")[0]
        assert main(["import", str(bag), "--map", str(BLUEROV_MAP), "--out", str(out / name)]) == 0
        runs[name] = out / name / "run.csv"
    assert len(runs) == 6
    return runs


def _table_after(name: str, marker: str) -> dict[str, list[str]]:
    """The rows (first cell -> the other cells) of the markdown table after ``marker`` in doc ``name``."""
    text = _doc(name)
    assert marker in text, f"{name}: the marker {marker!r} is gone; realign the test with the doc"
    rows = {}
    for line in text.split(marker, 1)[1].lstrip().splitlines():
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] not in ("run", "") and not set(cells[0]) <= set("-"):
            rows[cells[0]] = cells[1:]
    assert rows, f"{name}: no table after {marker!r}"
    return rows


def test_validation_md_sensor_check_table(bluerov_runs):
    from odin_ocp.validation.comparison.sensor_checks import check_sensors
    from odin_ocp.validation.runs.run_file import read_run

    doc = "docs/validation.md"
    rows = _table_after(doc, "<!-- checked: tests/test_docs.py test_validation_md_sensor_check_table -->")
    assert set(rows) == set(bluerov_runs)
    for name, cells in rows.items():
        checks = check_sensors(read_run(bluerov_runs[name]))
        attitude = next(c for c in checks.checks if c.check == "attitude vs rates")
        depth = next(c for c in checks.checks if c.check == "depth vs depth_pressure")
        for k, channel in enumerate(("phi", "theta", "psi")):
            _same(doc, cells[k], attitude.size[channel], f"{name} {channel}")
        assert cells[3] == (", ".join(checks.distrusted) or "none"), f"{doc}: {name} left out {cells[3]!r}"
        before, after = (c.strip() for c in cells[4].split("/"))
        _same(doc, before, depth.extra["std_before_lever_arm"], f"{name} depth std before")
        _same(doc, after, depth.size["z"], f"{name} depth std after")
        _same(doc, cells[5], depth.extra["lever_arm_x"], f"{name} lever arm")


def test_tutorial_chapter_3_quotes_the_sensor_check(bluerov_runs):
    from odin_ocp.validation.comparison.sensor_checks import check_sensors
    from odin_ocp.validation.runs.run_file import read_run

    doc = "docs/tutorial.md"
    checks = check_sensors(read_run(bluerov_runs["yaw_2"]))
    attitude = next(c for c in checks.checks if c.check == "attitude vs rates")
    phi, theta, psi, windows, noise = _quoted(doc, r"> phi, theta, psi: the fused attitude drifts ([\d.]+), ([\d.]+), "
                                                   r"([\d.]+) deg per 2 s from the integral of > p, q, r \(median of "
                                                   r"(\d+) windows restarted from the measured attitude; the noise "
                                                   r"explains ([\d.]+) deg")
    for quoted, channel in zip((phi, theta, psi), ("phi", "theta", "psi")):
        _same(doc, quoted, attitude.size[channel], f"yaw_2 {channel} drift")
    assert int(windows) == attitude.windows
    _same(doc, noise, max(attitude.explained.values()), "the noise explained")
    assert checks.distrusted == ("phi", "theta", "psi")
    arm, = _quoted(doc, r"a lever arm of ([\d.]+) m along the body x axis is allowed")
    depth = next(c for c in checks.checks if c.check == "depth vs depth_pressure")
    _same(doc, arm, depth.extra["lever_arm_x"], "the lever arm")


@pytest.mark.slow
def test_tutorial_chapter_3_fit_table_is_compare(bluerov_runs):
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.comparison.compare import compare_run
    from odin_ocp.validation.runs.run_file import read_run

    doc = "docs/tutorial.md"
    rows = _table_after(doc, "<!-- checked: tests/test_docs.py test_tutorial_chapter_3_fit_table_is_compare -->")
    assert set(rows) == set(bluerov_runs)
    vehicle = load_vehicle(ROOT / "problems" / "bluerov_2016.yaml")
    for name, cells in rows.items():
        # The fit % does not depend on the signatures: the same numbers as compare prints.
        fit = compare_run(read_run(bluerov_runs[name]), vehicle, signatures=False).fit_percent("post")
        for quoted, channel in zip(cells, ("z", "phi", "theta", "psi", "p", "q", "r")):
            _same(doc, quoted, fit[channel], f"{name} fit % of {channel}")


@pytest.mark.slow
def test_tutorial_chapter_3_yaw_turn_times(tmp_path):
    import json

    doc = "docs/tutorial.md"
    problem = str(ROOT / "problems" / "bluerov_2016_yaw_180.yaml")
    assert main(["solve", problem, "--out", str(tmp_path / "published"), "--no-figures"]) == 0
    assert main(["solve", problem, "--vehicle", str(ROOT / "problems" / "bluerov_2016_pem.yaml"),
                 "--out", str(tmp_path / "pem"), "--no-figures"]) == 0
    published = json.loads((tmp_path / "published" / "report.json").read_text())["schedule"]["final_time"]
    pem = json.loads((tmp_path / "pem" / "report.json").read_text())["schedule"]["final_time"]
    quoted, push, brake = _quoted(doc, r"With the published final values the turn takes T = ([\d.]+) s: full yaw "
                                       r"torque for ([\d.]+) s, then full reverse for ([\d.]+) s")
    durations = _schedule(tmp_path / "published")
    _same(doc, quoted, published, "T with the published final values")
    _same(doc, push, durations[0], "the push")
    _same(doc, brake, durations[-1], "the brake")
    assert len(durations) == 3 and durations[1] < 1e-6
    quoted, = _quoted(doc, r"prediction-error estimate, whose yaw damping is two to three times larger, T = ([\d.]+) s")
    _same(doc, quoted, pem, "T with the PEM estimate")
    share, = _quoted(doc, r"disagree by (\d+) % on the time")
    _same(doc, share, 100 * (pem / published - 1), "the disagreement")


@pytest.mark.slow
def test_tutorial_chapter_3_turn_uncertainty(bluerov_runs, tmp_path, capsys):
    """Chapter 3's "How far can the turn be trusted?": its commands as written, its numbers."""
    import json

    doc, problem = "docs/tutorial.md", str(ROOT / "problems" / "bluerov_2016_yaw_180.yaml")
    vehicle = str(BLUEROV_MAP.parent / "bluerov_2016.yaml")
    fitted, left_out = ("yaw_1", "pitch_roll_1", "all_3"), ("yaw_2", "pitch_roll_2", "all_4")
    assert main(["fit", *(str(bluerov_runs[n]) for n in fitted), "--vehicle", vehicle, "--grey-box",
                 "--effect", "thruster_delay,reverse_gain", "--segments", "3", "--loss", "huber", "--channels",
                 "p,q,r", "--validate", *(str(bluerov_runs[n]) for n in left_out),
                 "--out", str(tmp_path / "fit")]) == 0
    capsys.readouterr()
    assert main(["solve", problem, "--vehicle", str(tmp_path / "fit" / "fitted_vehicle.yaml"), "--robust", "0.95",
                 "--no-figures", "--out", str(tmp_path / "robust")]) == 0
    printed = capsys.readouterr().out
    report = json.loads((tmp_path / "robust" / "report.json").read_text())
    block, robust = report["uncertainty"], report["robust"]
    t, std, first, mc, share = _quoted(doc, r"--out results/yaw_180_robust[\s\S]*?uncertainty: T = ([\d.]+) \+- ([\d.]+) s; end position std ([\d.]+) cm "
                                            r"\(first order\), ([\d.]+) cm \(Monte Carlo, 1000 samples, ...\); "
                                            r"within tolerance ([\d.]+)%\n")
    _same(doc, t, block["final_time"]["value"], "the turn's T")
    _same(doc, std, block["final_time"]["std"], "its std")
    _same(doc, first, 100 * block["miss"]["position"]["std"], "the position std, first order")
    _same(doc, mc, 100 * block["monte_carlo"]["position_std"], "the position std, Monte Carlo")
    _same(doc, share, 100 * block["monte_carlo"]["p_within_tolerance"], "the share within tolerance")
    first, mc, top = _quoted(doc, r"uncertainty: end attitude std ([\d.]+) deg \(first order\), ([\d.]+) deg "
                                  r"\(Monte Carlo\), most from (\S+)\n")
    _same(doc, first, block["miss"]["attitude"]["std"], "the attitude std, first order")
    _same(doc, mc, block["monte_carlo"]["attitude_std"], "the attitude std, Monte Carlo")
    assert top == block["attitude_ranking"][0]["parameter"] and top in printed
    held, = _quoted(doc, r"robust: ... what a pure yaw holds \(x, y, u, v\) ends within the tolerance in only ([\d.]+)%")
    _same(doc, held, 100 * robust["held_p_within_tolerance"], "the held share")
    assert "what a pure yaw holds (x, y, u, v)" in printed and robust["final_time"] == robust["nominal_final_time"]
    assert main(["diagnose", *(str(bluerov_runs[n]) for n in fitted), "--validate",
                 *(str(bluerov_runs[n]) for n in left_out), "--vehicle", vehicle, "--no-figures",
                 "--out", str(tmp_path / "d")]) == 0
    assert main(["solve", problem, "--vehicle", str(tmp_path / "d" / "fitted_vehicle.yaml"), "--uncertainty",
                 "--samples", "1000", "--no-figures", "--out", str(tmp_path / "diagnosed")]) == 0
    block = json.loads((tmp_path / "diagnosed" / "report.json").read_text())["uncertainty"]
    t, std, share = _quoted(doc, r"turns in T = ([\d.]+) \+- ([\d.]+) s, [\s\S]*?\n([\d.]+) % of its "
                                 r"samples end within")
    _same(doc, t, block["final_time"]["value"], "the diagnosed model's T")
    _same(doc, std, block["final_time"]["std"], "its std")
    _same(doc, share, 100 * block["monte_carlo"]["p_within_tolerance"], "its share within tolerance")
    spot, = _quoted(doc, r"those heights' own errors, an end position std of ([\d.]+) cm")
    _same(doc, spot, 100 * block["miss"]["position"]["std"], "the diagnosed end position std")
    mc, first = _quoted(doc, r"spread the heading by ([\d.]+) deg where the first order says ([\d.]+) deg")
    _same(doc, mc, block["monte_carlo"]["attitude_std"], "the diagnosed heading spread")
    _same(doc, first, block["miss"]["attitude"]["std"], "its first order")


# ------------------------------------------------------------------ docs/api.md: the Python API's worked example
def _api_example():
    import importlib.util

    spec = importlib.util.spec_from_file_location("examples_build", ROOT / "examples" / "build.py")
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    return build


def test_api_md_example_prints_what_it_quotes_and_the_demos_fit(shared_data, tmp_path, monkeypatch, capsys):
    """Every python block of docs/api.md's example, in order, in a directory holding only problems/;
    every line of its text blocks is printed, and the fit is what docs/tutorial.md quotes of the demo."""
    build = _api_example()
    doc = _doc("docs/api.md")
    (tmp_path / "problems").symlink_to(ROOT / "problems")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ODIN_OCP_SHARED_DATA", str(shared_data))
    namespace: dict = {}
    for block in build.python_blocks(doc):
        exec(compile(block, "docs/api.md", "exec"), namespace)  # noqa: S102 (the doc's own code)
    printed = capsys.readouterr().out.splitlines()
    quoted = [line for kind, text in build.parts(doc) if kind == "text" for line in text.splitlines()]
    assert quoted and [line for line in quoted if line not in printed] == []
    assert (tmp_path / "api_tour.png").is_file()
    # The fitted values the tutorial quotes of the demo (odin-ocp fit of its pool run).
    cx, cy, surge = _quoted("docs/tutorial.md", r"current cx = (-?[\d.]+), cy = (-?[\d.]+) m/s; drag surge = ([\d.]+)")
    params = namespace["result"].params
    _same("docs/tutorial.md", cx, params["current"]["cx"], "current cx (docs/api.md's fit)")
    _same("docs/tutorial.md", cy, params["current"]["cy"], "current cy (docs/api.md's fit)")
    _same("docs/tutorial.md", surge, params["drag"]["surge"], "drag surge (docs/api.md's fit)")


def test_the_examples_folder_holds_the_api_md_example():
    build = _api_example()
    doc = _doc("docs/api.md")
    assert (ROOT / "examples" / "api_tour.py").read_text() == build.script(doc), "run python examples/build.py"
    assert (ROOT / "examples" / "api_tour.ipynb").read_text() == build.notebook(doc), "run python examples/build.py"


def _rows_after(name: str, marker: str) -> list[list[str]]:
    """Every row of the markdown table after ``marker`` in doc ``name`` (cells, header left out)."""
    text = _doc(name)
    assert marker in text, f"{name}: the marker {marker!r} is gone; realign the test with the doc"
    rows = []
    for line in text.split(marker, 1)[1].lstrip().splitlines():
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] != "run" and not set(cells[0]) <= set("-"):
            rows.append(cells)
    return rows


@pytest.mark.slow
def test_chapter_3_validation_tables_are_the_diagnosis(bluerov_runs, tmp_path, capsys):
    """The tutorial's and validation.md's left-out fit % are what diagnose with no option gives (issue 27 item 27)."""
    import json

    fitted, left_out = ("yaw_1", "pitch_roll_1", "all_3"), ("yaw_2", "pitch_roll_2", "all_4")
    assert main(["diagnose", *(str(bluerov_runs[n]) for n in fitted), "--validate",
                 *(str(bluerov_runs[n]) for n in left_out), "--vehicle", str(BLUEROV_MAP.parent / "bluerov_2016.yaml"),
                 "--no-figures", "--json", "--out", str(tmp_path / "d")]) == 0
    report = json.loads(capsys.readouterr().out)
    ours = {e["run"]: e["final"]["fit_percent"] for e in report["validation"] + report["estimation"]}
    marker = "<!-- checked: tests/test_docs.py test_chapter_3_validation_tables_are_the_diagnosis (slow) -->"
    rows = _rows_after("docs/tutorial.md", marker)
    assert [(r[0], r[1]) for r in rows] == [("yaw_2", "r"), ("pitch_roll_2", "p"), ("pitch_roll_2", "q"),
                                            ("all_4", "p"), ("all_4", "q"), ("all_4", "r")]
    for run, channel, *_, quoted in rows:
        _same("docs/tutorial.md", quoted, ours[run][channel], f"{run} {channel}")
    for run, _, channels, *cells in _rows_after("docs/validation.md", marker):
        for channel, quoted in zip(channels.split(" / "), cells[2].split(" / ")):
            _same("docs/validation.md", quoted, ours[run][channel], f"{run} {channel}")
