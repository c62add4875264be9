"""Case files: loading, defaults, round trips, overrides, and every kind of bad input."""

from __future__ import annotations

import re
from pathlib import Path

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest.case import SCHEMA, Case, CaseError, load_case
from hypothesis import given, settings
from hypothesis import strategies as st

CASES = Path(__file__).resolve().parents[1] / "cases"


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# --- the shipped cases ------------------------------------------------------------------------------


def test_paper_default_is_the_papers_case():
    c = load_case(CASES / "paper-default.toml")
    kw = c.simulate_kwargs()
    layout, speed, steps = c.simulate_args()
    h = ah.Harvester.erturk2010()
    assert layout.n == 2
    # Vertical, d/b = 1, harvester 0 at the bottom (layout.vertical).
    np.testing.assert_allclose(layout.positions, [[0.0, -h.b / 2], [0.0, h.b / 2]])
    assert speed == 8.7 and kw["panels"] == 30 and steps == 13700 and kw["rho"] == 1.225
    assert kw["dt"] is None and kw["delta"] is None  # "auto": Δt = Δx/U∞, δ = Δx
    np.testing.assert_array_equal(kw["q0"], [[0.02, 0.0, 0.0], [-0.02, 0.0, 0.0]])
    np.testing.assert_array_equal(kw["qdot0"], np.zeros((2, 2)))
    assert kw["q0"].shape == (2, 3) and kw["qdot0"].shape == (2, 2)
    assert all(x == h for x in layout.harvesters)


def test_single_case():
    c = load_case(CASES / "single.toml")
    assert c.layout().n == 1
    np.testing.assert_array_equal(c.simulate_kwargs()["q0"], [[0.001, 0.0, 0.0]])


def test_shipped_sweep_files_load():
    from aeroharvest.sweep import load_sweep

    for p in CASES.glob("*.toml"):
        text = p.read_text()
        if "[sweep]" in text:
            sw = load_sweep(p)
            assert len(sw.points) >= 2
        else:
            load_case(p)


def test_defaults_and_round_trip():
    c = Case.from_dict({"layout": {"spacing_b": 2.0}})
    d = c.to_dict()
    assert d["flow"] == {"speed": 8.7, "rho": 1.225}
    assert d["layout"] == {"kind": "vertical", "n": 2, "spacing_b": 2.0}
    assert Case.from_dict(d) == c
    assert Case.from_dict(d).to_json() == c.to_json()
    np.testing.assert_allclose(c.layout().positions[:, 1], [-0.125, 0.125])  # d = 2b = 0.25 m


def test_toml_round_trip(tmp_path):
    """to_dict() written back as TOML loads to the same case (no None values, only TOML types)."""
    c = load_case(CASES / "paper-default.toml")

    def toml(d: dict) -> str:
        def val(v):
            if isinstance(v, bool):
                return "true" if v else "false"
            if isinstance(v, str):
                return f'"{v}"'
            if isinstance(v, list):
                return "[" + ", ".join(val(x) for x in v) + "]"
            return repr(v)

        lines = [f'name = "{d["name"]}"']
        for sec, tab in d.items():
            if isinstance(tab, dict):
                lines.append(f"[{sec}]")
                lines += [f"{k} = {val(v)}" for k, v in tab.items()]
        for t in d["harvesters"]:
            lines.append("[[harvesters]]")
            lines += [f"{k} = {val(v)}" for k, v in t.items()]
        return "\n".join(lines) + "\n"

    back = load_case(write(tmp_path, toml(c.to_dict())))
    assert back == c


def test_per_harvester_parameters_and_overrides():
    c = Case.from_dict(
        {
            "layout": {"kind": "tandem", "n": 2, "gap_b": 2.0},
            "harvester": {"R": 5e4},
            "harvesters": [{}, {"k_h": 5000.0}],
        }
    )
    h0, h1 = c.layout().harvesters
    assert h0.R == h1.R == 5e4
    assert h0.k_h == ah.Harvester().k_h and h1.k_h == 5000.0
    # Tandem: trailing edge of 0 to leading edge of 1 is gap_b semichords.
    seg = c.layout().segments()
    assert seg[1, 0, 0] - seg[0, 1, 0] == pytest.approx(2.0 * h0.b)


def test_with_overrides_replaces_the_other_unit():
    c = Case.from_dict({"layout": {"spacing": 0.125}})
    c2 = c.with_overrides({"layout.spacing_b": 3.0, "flow.speed": 9.0, "harvester.R": 1e4, "numerics.panels": 10})
    assert "spacing" not in c2.data["layout"]
    assert c2.layout().positions[1, 1] - c2.layout().positions[0, 1] == pytest.approx(3.0 * 0.125)
    assert c2.speed == 9.0 and c2.harvesters()[0].R == 1e4 and c2.panels == 10
    assert c.data["layout"] == {"kind": "vertical", "n": 2, "spacing": 0.125}  # original unchanged
    c4 = c.with_overrides({"layout.kind": "tandem", "layout.spacing": None, "layout.gap_b": 2.0})
    assert c4.data["layout"] == {"kind": "tandem", "n": 2, "gap_b": 2.0}
    c3 = c.with_overrides({"harvesters.1.R": 2e4})
    assert [h.R for h in c3.harvesters()] == [1e5, 2e4]


def test_with_steps_drops_snapshots_past_the_end():
    c = load_case(CASES / "paper-default.toml")
    short = c.with_steps(1000)
    assert short.steps == 1000 and short.data["output"]["snapshots"] == [470, 1000]
    assert c.with_steps(20000).data["output"]["snapshots"] == [470, 3390, 13700]
    with pytest.raises(CaseError, match="numerics.steps"):
        c.with_steps(0)


def test_antiphase_and_scalar_initial_state_follow_n():
    c = Case.from_dict({"layout": {"n": 3, "spacing_b": 1.5}, "initial": {"h": 0.01, "antiphase": True}})
    q0, _ = c.initial_state()
    np.testing.assert_array_equal(q0[:, 0], [0.01, -0.01, 0.01])
    c4 = c.with_overrides({"layout.n": 4})
    np.testing.assert_array_equal(c4.initial_state()[0][:, 0], [0.01, -0.01, 0.01, -0.01])


def test_positions_layout():
    c = Case.from_dict({"layout": {"kind": "positions", "positions": [[0, 0], [0.5, 0.3], [1.0, 0.0]]}})
    assert c.n == 3
    np.testing.assert_array_equal(c.layout().positions, [[0, 0], [0.5, 0.3], [1.0, 0.0]])


def test_output_path_is_relative_to_the_case_file(tmp_path):
    p = write(tmp_path, '[layout]\nspacing_b = 1\n[output]\npath = "out/r.nc"\n')
    assert load_case(p).output_path() == tmp_path / "out" / "r.nc"


# --- bad input: the message names file, key and allowed range ----------------------------------------


def expect_error(tmp_path: Path, text: str, *fragments: str) -> CaseError:
    p = write(tmp_path, text)
    with pytest.raises(CaseError) as e:
        load_case(p)
    msg = str(e.value)
    assert str(p) in msg, msg
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"
    assert isinstance(e.value, ValueError)
    return e.value


def test_invalid_toml_names_file_and_line(tmp_path):
    e = expect_error(tmp_path, '[flow]\nspeed = 8.7\nrho = = 1.2\n', "invalid TOML", "line 3")
    assert e.key is None


def test_unknown_key(tmp_path):
    e = expect_error(tmp_path, "[flow]\nsped = 8.7\n", "flow.sped", "unknown key", "speed, rho")
    assert e.key == "flow.sped"
    expect_error(tmp_path, "[flw]\nspeed = 8.7\n", "flw", "unknown key")
    expect_error(tmp_path, "[harvester]\nRR = 3\n", "harvester.RR", "unknown key")
    expect_error(tmp_path, "[layout]\nspacing_b = 1\n[[harvesters]]\nfoo = 1\n[[harvesters]]\n", "harvesters.0.foo")


def test_wrong_type(tmp_path):
    expect_error(tmp_path, '[flow]\nspeed = "fast"\n', "flow.speed", "a number in [0.001, 10000] (m/s)", "'fast'")
    expect_error(tmp_path, "[numerics]\npanels = 30.5\n", "numerics.panels", "an integer in [2, 1000]")
    expect_error(tmp_path, "[numerics]\npanels = true\n", "numerics.panels", "an integer")
    expect_error(tmp_path, '[numerics]\ndt = "small"\n', "numerics.dt", '"auto" or a number in [1e-09, 1000] (s)')
    expect_error(tmp_path, "[output]\nplot = 1\n", "output.plot", "true or false")
    expect_error(tmp_path, "flow = 3\n", "flow", "must be a table")


def test_value_out_of_range(tmp_path):
    expect_error(tmp_path, "[flow]\nspeed = -1.0\n", "flow.speed", "[0.001, 10000]", "-1.0")
    expect_error(tmp_path, "[flow]\nspeed = 0\n", "flow.speed", "[0.001, 10000]")
    expect_error(tmp_path, "[numerics]\npanels = 1\n", "numerics.panels", "[2, 1000]")
    expect_error(tmp_path, "[numerics]\ntol = 1.5\n", "numerics.tol", "(0, 0.001]")
    expect_error(tmp_path, "[numerics]\nwake_tol = 1e-3\n", "numerics.wake_tol", "[1e-13, 1e-06]")
    expect_error(tmp_path, "[numerics]\nwake_chords = 'auto'\n", "numerics.wake_chords", '"none" or a number in [1, inf) (chords)')
    expect_error(tmp_path, "[numerics]\nwake_solver = 'magic'\n", "numerics.wake_solver", "'direct', 'fmm'")
    expect_error(tmp_path, "[layout]\nspacing_b = 1\n[numerics]\nsteps = 100\n[output]\nsnapshots = [50, 200]\n", "output.snapshots", "[0, 100]")
    expect_error(tmp_path, "[layout]\nspacing_b = 1\n[initial]\nh = [0.02, nan]\n", "initial.h", "[-1, 1] (m), and within limits.max_plunge", "item 1")
    expect_error(tmp_path, "[layout]\nspacing_b = 1\n[initial]\ntheta = [0, 0, 0]\n", "initial.theta", "n = 2")


def test_harvester_errors_name_the_key(tmp_path):
    expect_error(tmp_path, "[layout]\nspacing_b = 1\n[harvester]\nR = -5.0\n", "harvester.R", "in (0, inf) (ohm)")
    expect_error(tmp_path, "[layout]\nspacing_b = 1\n[harvester]\na = 2.0\n", "harvester.a", "[-1, 1]")
    expect_error(
        tmp_path, "[layout]\nspacing_b = 1\n[[harvesters]]\n[[harvesters]]\nI_p = 1e-6\n", "harvesters.1.I_p", "positive-definite"
    )
    expect_error(tmp_path, "[layout]\nspacing_b = 1\n[[harvesters]]\n", "harvesters", "1 tables", "n = 2")


def test_layout_inconsistencies(tmp_path):
    expect_error(tmp_path, "[layout]\nkind = 'vertical'\n", "layout.spacing", "required")
    expect_error(tmp_path, "[layout]\nspacing = 0.1\nspacing_b = 1\n", "layout.spacing_b", "not both")
    expect_error(tmp_path, "[layout]\nspacing_b = 1\ngap = 0.1\n", "layout.gap", "not used by kind = 'vertical'")
    expect_error(tmp_path, "[layout]\nkind = 'single'\nn = 2\n", "layout.n", "must be 1")
    expect_error(tmp_path, "[layout]\nkind = 'positions'\n", "layout.positions", "required")
    expect_error(tmp_path, "[layout]\nkind = 'positions'\npositions = [[0, 0], [1]]\n", "layout.positions", "item 1")


@pytest.mark.parametrize("key,value,allowed", [
    ("k_h", "nan", "a number in (0, inf) (N/m^2)"), ("k_h", "0.0", "a number in (0, inf) (N/m^2)"),
    ("d_h", "-1.0", "a number in [0, inf)"), ("a", "nan", "a number in [-1, 1] (1)"),
    ("x_theta", "nan", "a finite number (1)"),
])
def test_a_harvester_value_out_of_range_gets_the_range(tmp_path, key, value, allowed):
    # NaN had "must be a number (N/m^2)", without the range that Harvester then checks
    expect_error(tmp_path, f"[layout]\nspacing_b = 1\n[harvester]\n{key} = {value}\n", f"harvester.{key}", allowed)


def test_a_staggered_row_too_far_downstream_names_the_stagger(tmp_path):
    text = "[layout]\nkind = 'staggered'\nspacing_b = 1\nstagger_b = 1e9\n"
    expect_error(tmp_path, text, "layout.stagger_b", "positions must lie within")
    expect_error(tmp_path, text.replace("1e9", "1").replace("spacing_b = 1", "spacing_b = 1e9"), "layout.spacing_b",
                 "positions must lie within")


def test_overlapping_plates_name_the_pair(tmp_path):
    """layout.py's gap check, reached through the case loader: the error names the pair and the key."""
    # Reference points 0.1 b = 0.0125 m apart, below the 0.1 chord = 0.025 m minimum gap.
    e = expect_error(tmp_path, "[layout]\nn = 3\nspacing_b = 0.1\n", "layout.spacing_b", "harvesters 0 and 1")
    assert "0.1 chord" in str(e)
    # Overlap: two positions on top of each other (plates cross) -> "overlap or touch".
    expect_error(
        tmp_path,
        "[layout]\nkind = 'positions'\npositions = [[0, 0], [1.0, 0.0], [1.1, 0.0]]\n",
        "layout.positions",
        "harvesters 1 and 2",
        "overlap or touch",
    )


def test_overrides_are_validated():
    c = load_case(CASES / "paper-default.toml")
    with pytest.raises(CaseError, match=r"flow\.speed.*\[0.001, 10000\]"):
        c.with_overrides({"flow.speed": -3.0})
    with pytest.raises(CaseError, match=r"flow\.sped"):
        c.with_overrides({"flow.sped": 3.0})
    with pytest.raises(CaseError, match=r"harvesters\.5\.R.*\[0, 1\]"):
        c.with_overrides({"harvesters.5.R": 3.0})
    # the index counts the harvesters of the layout as overridden, whatever the order of the keys
    for overrides in ({"layout.n": 3, "harvesters.2.R": 3.0}, {"harvesters.2.R": 3.0, "layout.n": 3}):
        three = c.with_overrides({**overrides, "initial.h": [0.02, -0.02, 0.01]})
        assert [h.R for h in three.harvesters()][2] == 3.0
        assert three.harvesters()[0].R == c.harvesters()[0].R
    with pytest.raises(CaseError, match=r"harvesters\.3\.R.*\[0, 2\]"):
        c.with_overrides({"layout.n": 3, "harvesters.3.R": 3.0, "initial.h": [0.0, 0.0, 0.0]})


def test_simulate_kwargs_fit_the_simulator():
    """simulate(*args, **kwargs) accepts what the case gives; options it lacks are refused by name."""
    import inspect

    accepted = set(inspect.signature(ah.simulate).parameters)
    c = load_case(CASES / "paper-default.toml")
    assert set(c.simulate_kwargs()) <= accepted
    fmm = c.with_overrides({"numerics.wake_solver": "fmm"})
    if "wake_solver" in accepted:
        assert fmm.simulate_kwargs()["wake_solver"] == "fmm"
    else:
        with pytest.raises(CaseError, match="numerics.wake_solver.*not supported"):
            fmm.simulate_kwargs()
    far = c.with_overrides({"numerics.wake_chords": 20.0, "numerics.wake_tol": 1e-8})
    if "wake_chords" in accepted:
        assert far.simulate_kwargs()["wake_chords"] == 20.0 and c.simulate_kwargs()["wake_chords"] is None
    lim = c.with_overrides({"limits.max_plunge": 0.1, "limits.min_gap": 0.002, "numerics.circuit": "exact"})
    kw = lim.simulate_kwargs()
    assert (kw["max_plunge"], kw["min_gap"], kw["circuit"]) == (0.1, 0.002, "exact")
    assert c.simulate_kwargs()["max_plunge"] is None  # "auto": the simulator's default bound


def test_a_short_case_runs(tmp_path):
    """End to end through the real simulator: a case file gives a Result with the case's inputs."""
    p = write(tmp_path, "[layout]\nkind = 'single'\n[numerics]\npanels = 8\nsteps = 30\n[flow]\nspeed = 9.0\n"
                        "[initial]\nh = 0.001\n[harvester]\nR = 5e4\n")
    c = load_case(p)
    res = ah.simulate(*c.simulate_args(), **c.simulate_kwargs())
    assert res.ds.sizes["time"] == 31 and res.ds.attrs["status"] == "completed"
    assert res.ds["h"].values[0, 0] == 0.001
    assert res.case["layout"]["harvesters"][0]["R"] == 5e4


def test_missing_file_is_a_case_error(tmp_path):
    with pytest.raises(CaseError, match="cannot read"):
        load_case(tmp_path / "nope.toml")


@settings(max_examples=60, deadline=None)
@given(
    speed=st.floats(0.1, 50.0),
    spacing_b=st.floats(1.0, 20.0),
    n=st.integers(1, 4),
    panels=st.integers(2, 60),
    R=st.floats(1e2, 1e7),
)
def test_valid_cases_round_trip(speed, spacing_b, n, panels, R):
    """Property: every valid case survives to_dict/from_dict and its layout matches its spacing."""
    c = Case.from_dict(
        {
            "flow": {"speed": speed},
            "numerics": {"panels": panels},
            "layout": {"n": n, "spacing_b": spacing_b},
            "harvester": {"R": R},
        }
    )
    assert Case.from_dict(c.to_dict()) == c
    y = c.layout().positions[:, 1]
    np.testing.assert_allclose(np.abs(np.diff(y)), spacing_b * 0.125)
    assert c.simulate_kwargs()["q0"].shape == (n, 3)


_VALUES = st.one_of(st.integers(), st.floats(), st.text(max_size=5), st.booleans(),
                   st.lists(st.one_of(st.integers(), st.floats()), max_size=3))


@st.composite
def _case_tables(draw):
    """Case tables whose keys are mostly the schema's own (so that the type and range checks are
    reached, not only the unknown-key one), with values of any type."""
    # half of them start from a valid layout, so that some tables are accepted
    d = {"layout": {"kind": "single"}} if draw(st.booleans()) else {}
    for section in draw(st.lists(st.sampled_from(sorted(SCHEMA)), unique=True, max_size=4)):
        keys = st.one_of(st.sampled_from(sorted(SCHEMA[section])), st.text(min_size=1, max_size=8))
        d.setdefault(section, {}).update(draw(st.dictionaries(keys, _VALUES, max_size=4)))
    return d


@settings(max_examples=300, deadline=None)
@given(_case_tables())
def test_random_tables_raise_only_case_errors(d):
    """Property: any table gives a valid Case or a CaseError naming a key of the table (never
    another exception type)."""
    try:
        c = Case.from_dict(d)
    except CaseError as e:
        if e.key:  # a key of the table, or a key of the schema (e.g. a required one left out)
            section, _, name = e.key.partition(".")
            name = re.sub(r"\[\d+\]$", "", name)  # an element of a list, e.g. initial.h[1]
            assert section in SCHEMA or section in d, e.key
            assert not name or name in SCHEMA.get(section, {}) or name in d.get(section, {}), e.key
        return
    # what was accepted survives its own round trip
    assert Case.from_dict(c.to_dict()) == c


@pytest.mark.parametrize("params, key", [({"m": 1.7799, "m_f": -1.0}, "harvester.m_f"), ({"x_theta": 5.0}, "harvester.x_theta"),
                                         ({"m": -1.0}, "harvester.m")])
def test_a_bad_harvester_value_names_its_own_key(params, key):
    from aeroharvest.case import Case, CaseError

    with pytest.raises(CaseError) as e:
        Case.from_dict({"layout": {"kind": "single"}, "harvester": params})
    assert e.value.key == key


def test_output_path_must_be_netcdf():
    from aeroharvest.case import Case, CaseError

    with pytest.raises(CaseError, match=r"output.path: must name a NetCDF file ending in .nc, got 'x.csv'"):
        Case.from_dict({"layout": {"kind": "single"}, "output": {"path": "x.csv"}})


@pytest.mark.parametrize("section, key, value, where, says", [
    ("numerics", "steps", 50_000_000, "numerics.steps", r"\[1, 1e\+07\]"),
    ("numerics", "tol", 0.01, "numerics.tol", r"\(0, 0\.001\]"),
    # limits that depend on other keys: the simulator's own checks, run when the case loads
    ("numerics", "delta", 1.0, "numerics.delta", r"\[0, 0\.25\] m \(at most the chord\)"),
    ("numerics", "delta_plate", 0.3, "numerics.delta_plate", r"\[0, 0\.25\] m"),
    ("initial", "h", 0.3, "initial.h", r"plunge \|h\| = 0\.3 m exceeds max_plunge = 0\.25 m \(limits\.max_plunge\)"),
    ("initial", "theta", 1.2, "initial.theta", r"pitch \|theta\| = 1\.2 rad exceeds max_pitch"),
])
def test_a_case_that_loads_is_one_the_simulator_accepts(section, key, value, where, says):
    # each of these passed the case's checks once and then failed in simulate, with a traceback
    with pytest.raises(CaseError, match=says) as e:
        Case.from_dict({"layout": {"kind": "single"}, section: {key: value}})
    assert e.value.key == where


def test_plates_too_close_for_min_gap_name_it():
    with pytest.raises(CaseError, match=r"closer than min_gap = 0\.2 m.*limits\.min_gap") as e:
        Case.from_dict({"layout": {"kind": "vertical", "spacing_b": 1.0}, "limits": {"min_gap": 0.2}})
    assert e.value.key == "limits.min_gap"


def test_a_flutter_case_is_not_held_to_the_simulators_checks(tmp_path):
    # the flutter search takes the layout and a few numerics; an initial plunge beyond the run's
    # limits does not concern it
    from aeroharvest.flutter_case import load_flutter_case

    f = tmp_path / "fl.toml"
    f.write_text('[layout]\nkind = "single"\n[initial]\nh = 0.3\n')
    layout, _ = load_flutter_case(f)
    assert layout.n == 1
    with pytest.raises(CaseError, match="initial.h"):
        load_case(f)  # the same file as a simulation case


def test_harvester_override_sets_every_harvester_over_the_per_harvester_tables():
    # A sweep over harvester.R of a case with [[harvesters]] R had run every point with the tables'
    # R = [1e5, 2e5] (they win over [harvester]) while the index labelled it 5e4 or 3e5.
    c = Case.from_dict({"layout": {"spacing_b": 1.0}, "harvesters": [{"R": 1e5, "k_h": 5000.0}, {"R": 2e5}]})
    assert [h.R for h in c.harvesters()] == [1e5, 2e5]
    every = c.with_overrides({"harvester.R": 5e4})
    assert [h.R for h in every.harvesters()] == [5e4, 5e4]
    assert every.harvesters()[0].k_h == 5000.0  # the tables' other keys stay
    assert every.data["harvesters"] == [{"k_h": 5000.0}, {}]
    # harvesters.I.X is applied after harvester.X, whatever the order of the keys
    for overrides in ({"harvester.R": 5e4, "harvesters.1.R": 7e4}, {"harvesters.1.R": 7e4, "harvester.R": 5e4}):
        assert [h.R for h in c.with_overrides(overrides).harvesters()] == [5e4, 7e4]
    # no per-harvester key left: the case without [[harvesters]]; None: Table 2's value everywhere
    plain = Case.from_dict({"layout": {"spacing_b": 1.0}, "harvesters": [{"R": 1e5}, {"R": 2e5}]})
    assert plain.with_overrides({"harvester.R": 3e5}).data["harvesters"] == []
    assert plain.with_overrides({"harvester.R": 3e5}) == Case.from_dict({"layout": {"spacing_b": 1.0}, "harvester": {"R": 3e5}})
    assert [h.R for h in plain.with_overrides({"harvester.R": None}).harvesters()] == [ah.Harvester.erturk2010().R] * 2
    assert c.data["harvesters"] == [{"R": 1e5, "k_h": 5000.0}, {"R": 2e5}]  # the original is unchanged


def test_a_flutter_case_or_a_sweep_file_is_named_as_such_with_its_command(tmp_path):
    # `aeroharvest run` on them had said "flutter: unknown key; allowed top-level keys: ..."
    layout = '[layout]\nspacing_b = 1.0\n'
    e = expect_error(tmp_path, layout + '[flutter]\nmethod = "linear"\n', "flutter: this is a flutter case",
                     "[flutter] table", f"aeroharvest flutter {tmp_path / 'case.toml'}")
    assert e.key == "flutter"
    e = expect_error(tmp_path, layout + "[sweep.grid]\n'flow.speed' = [8.0, 9.0]\n", "sweep: this is a sweep file",
                     f"aeroharvest sweep {tmp_path / 'case.toml'}")
    assert e.key == "sweep"
    with pytest.raises(CaseError, match=r"<dict>: flutter: this is a flutter case .* `aeroharvest flutter FILE`"):
        Case.from_dict({"layout": {"spacing_b": 1.0}, "flutter": {}})
    expect_error(tmp_path, layout + "[flutterr]\n", "flutterr: unknown key")  # other keys as before
    # each file still loads with its own command's loader
    from aeroharvest.flutter_case import load_flutter_case
    from aeroharvest.sweep import load_sweep

    f = write(tmp_path, layout + '[flutter]\nmethod = "linear"\n', "f.toml")
    assert load_flutter_case(f)[1]["method"] == "linear"
    s = write(tmp_path, layout + "[sweep.grid]\n'flow.speed' = [8.0, 9.0]\n", "s.toml")
    assert len(load_sweep(s).points) == 2


def test_a_case_maps_its_initial_rates_and_sizes_its_lengths_by_harvester_0():
    # A second mutation review (physics modules): ḣ and θ̇ swapped, and the *_b lengths taken from the
    # last harvester's semichord, had passed every test
    import aeroharvest as ah

    c = Case.from_dict({"layout": {"kind": "vertical", "n": 2, "spacing_b": 3.0},
                        "initial": {"hdot": [0.1, -0.1], "thetadot": 0.2, "h": 0.01}})
    q0, qdot0 = c.initial_state()
    assert qdot0.tolist() == [[0.1, 0.2], [-0.1, 0.2]] and q0[:, 0].tolist() == [0.01, 0.01]
    mixed = Case.from_dict({"layout": {"kind": "vertical", "n": 2, "spacing_b": 3.0},
                            "harvesters": [{"b": 0.1}, {"b": 0.2}]})
    y = mixed.layout().positions[:, 1]
    assert abs(y[0] - y[1]) == pytest.approx(3.0 * 0.1)  # in semichords of harvester 0
    assert mixed.harvesters()[1].b == 0.2 and ah.Harvester.erturk2010().b != 0.1  # not the default's


def test_a_case_from_a_python_simulation_runs_it_bit_for_bit():
    """An API user's review, 2026-12-25: a sweep's base had to be a case dictionary, so layouts and
    harvesters built in Python had to be written again in another vocabulary (semichords, kinds)."""
    import aeroharvest as ah
    from aeroharvest.case import Case
    from aeroharvest.sweep import Sweep

    h = ah.Harvester.erturk2010()
    lay = ah.vertical([h, h.replace(R=2e5, k_h=1.1 * h.k_h)], spacing=h.b)
    kw = {"panels": 8, "q0": [[0.01, 0.0, 0.0], [-0.01, 0.01, 0.5]], "qdot0": [[0.1, 0.0], [0.0, 0.2]],
          "snapshots": [5], "wake_chords": 5.0, "dt": 2.5e-3, "max_pitch": 0.9, "rho": 1.2}
    case = Case.from_simulation(lay, 9.0, 30, name="mine", **kw)
    assert case.layout() == lay and case.data["name"] == "mine" and len(case.data["harvesters"]) == 2
    a = ah.simulate(lay, 9.0, 30, **kw)
    b = ah.simulate(*case.simulate_args(), **case.simulate_kwargs())
    for v in ("h", "theta", "V", "wake_x"):
        np.testing.assert_array_equal(a.ds[v].values, b.ds[v].values)
    # equal harvesters are one [harvester] table; a sweep varies them over it
    same = Case.from_simulation(ah.tandem(h, 2, gap=h.b), 9.0, 30)
    assert same.data["harvester"]["R"] == h.R and not same.data.get("harvesters")
    import inspect

    defaults = {k: p.default for k, p in inspect.signature(ah.simulate).parameters.items()}
    kw_back = same.simulate_kwargs()  # simulate's own defaults come back, None ("auto") included
    assert {k: kw_back[k] for k in ("dt", "delta", "tol", "max_pitch", "wake_chords", "min_gap", "circuit")} == \
        {k: defaults[k] for k in ("dt", "delta", "tol", "max_pitch", "wake_chords", "min_gap", "circuit")}
    points = Sweep.grid(same, {"harvester.R": [1e5, 2e5]}).point_params()
    assert [Case.from_dict(p["case"]).harvesters()[1].R for p in points] == [1e5, 2e5]
    # what simulate refuses, refused with simulate's own message (its check_arguments; a diff review had
    # found extra columns cut and 5.7 taken as step 5)
    for kw in ({"q0": [[0.01, 0.0, 0.0]]}, {"q0": [[0.01, 0, 0, 7], [0, 0, 0, 0]]}, {"qdot0": np.zeros((2, 4))},
               {"snapshots": [5.7]}, {"snapshots": [5.0]}, {"snapshots": [True]}, {"snapshots": 5},
               {"speed": -9.0}, {"panels": 1}):
        run = {"speed": 9.0, **kw}
        speed = run.pop("speed")
        with pytest.raises(ValueError) as theirs:
            ah.simulate(lay, speed, 30, **run)
        with pytest.raises(ValueError) as ours:
            Case.from_simulation(lay, speed, 30, **run)
        assert str(ours.value) == str(theirs.value)
    with pytest.raises(TypeError, match="layout must be an aeroharvest.Layout, got Harvester"):
        Case.from_simulation(h, 9.0, 30)
    with pytest.raises(TypeError, match="simulate's arguments of the run, not attrs, progress"):
        Case.from_simulation(lay, 9.0, 30, progress=True, attrs={"a": 1})
    assert Case.from_simulation(lay, 9.0, 30, snapshots=np.array([3, 1]), qdot0=np.zeros((2, 3))).data["output"][
        "snapshots"] == [3, 1]
