"""The two differences between the five-state and the traditional model as switches:
``backlash`` (time-varying | constant) and ``free_damping`` (off | on), each pinned by what
it changes, against a closed form and the reference integrator (tests/reference.py, which
has the same two switches), through every command and in files."""

import warnings

import h5py
import numpy as np
import pytest
from reference import reference_orbit

import taichi_gear as tg
from taichi_gear.files.hdf5 import model_and_numerics
from taichi_gear.jobs.maps import MapResult
from taichi_gear.jobs.sweep import SweepResult
from taichi_gear.params import ModelParams
from taichi_gear_cli.main import main

SHORT = ["--transient", "100", "--record", "64"]
LOADERS = {"trajectory": tg.TrajectoryResult, "sweep": SweepResult, "map": MapResult}


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def settled_start(omega, F, eps, **model):
    """A strobe point of the attractor the default start reaches (500 + 120 periods)."""
    return tg.trajectory(omega, F, eps, **model).strobe[-1]


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_free_damping_on_decays_the_free_flight_velocity_at_two_zeta():
    """With no load and no error (F = ε = 0) and the teeth apart from the start, the motion
    is free flight: x'' = −c0 x'. Off (c0 = 0) the velocity stays v0; on, it decays as
    v0·e^{−2ζt} and x tends to x0 + v0/(2ζ) = 0.357, inside the backlash, so the teeth
    never meet. (Off, the comparison stops where they meet.)"""
    v0, zeta = 0.05, 0.07
    for switch, rate in (("off", 0.0), ("on", 2 * zeta)):
        r = tg.trajectory(1.0, 0.0, 0.0, x0=0.0, v0=v0, transient=0, record=64,
                          free_damping=switch)
        t, x, v, state = (r.history[k] for k in ("t", "x", "v", "state"))
        met = np.flatnonzero(state != 2)
        free = np.arange(t.size) < (met[0] if met.size else t.size)
        assert free.sum() > 100 and (state[free] == 2).all()
        np.testing.assert_allclose(v[free], v0 * np.exp(-rate * t[free]), rtol=1e-10, atol=0)
        travel = v0 * t if rate == 0 else v0 * (1 - np.exp(-rate * t)) / rate
        np.testing.assert_allclose(x[free], travel[free], rtol=1e-10, atol=1e-15)
        # off, the teeth meet once x reaches Dd; on, they never do
        assert (state != 2).any() == (switch == "off")


def test_free_damping_on_follows_the_reference_with_damping_at_all_times():
    """Time-varying backlash, damping 2ζx′ at all times: 64 periods from a point of the
    attractor, strobe points against the reference's (its free_damping = "on")."""
    z = settled_start(1.8, 0.1, 0.25, free_damping="on")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = tg.trajectory(1.8, 0.1, 0.25, x0=z[0], v0=z[1], transient=0, record=64,
                          free_damping="on")
    ref = reference_orbit(1.8, 0.1, 0.25, x0=z[0], v0=z[1], n_periods=64, free_damping="on")
    assert np.abs(r.strobe - ref["strobe"][1:]).max() < 1e-7
    damping = ref["contact_time_integral"] / (64 * 2 * np.pi / 1.8)
    assert damping == pytest.approx(0.14)  # 2ζ at all times: the mean damping
    assert r.contact_damping == pytest.approx(damping, rel=1e-9)


def test_a_constant_backlash_puts_the_contacts_where_the_reference_has_them():
    """A constant half-backlash b = Ds = 0.89 at every phase, contact-only damping: the
    engine's crossings of the line x = Ds are then the drive-side contact entries and exits,
    and they fall at the reference's contact events (its backlash = "constant"), in the
    double-tooth zone too, where the time-varying backlash has its contact at Dd."""
    model = {"backlash": "constant", "backlash_value": 0.89}
    z = settled_start(1.8, 0.1, 0.25, **model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = tg.trajectory(1.8, 0.1, 0.25, x0=z[0], v0=z[1], transient=0, record=64, **model)
    ref = reference_orbit(1.8, 0.1, 0.25, x0=z[0], v0=z[1], n_periods=64,
                          backlash="constant", b=0.89)
    contacts = np.sort([e[0] for e in ref["contact_events"] if e[1] > 0])
    crossings = np.sort(r.sections["p"]["t"])
    assert contacts.size == crossings.size > 40
    np.testing.assert_allclose(crossings, contacts, atol=1e-8, rtol=0)  # measured 4e-10
    phase = (contacts * 1.8 / (2 * np.pi)) % 1.0
    assert (phase < r.params.eps_m - 1).any()  # some in the double-tooth zone


def test_the_traditional_model_is_the_two_switches_together():
    """On the piecewise tables the traditional model of MODEL.md §7 is the five-state
    model with a constant backlash and free damping on: the same run, bit for bit."""
    traditional = tg.trajectory(2.0, 0.1, 0.25, model="traditional", transient=100,
                                record=64)
    switches = tg.trajectory(2.0, 0.1, 0.25, backlash="constant", free_damping="on",
                             transient=100, record=64)
    np.testing.assert_array_equal(traditional.strobe, switches.strobe)
    np.testing.assert_array_equal(traditional.history["x"], switches.history["x"])
    assert traditional.code == switches.code and traditional.tle == switches.tle


def test_a_model_brings_its_switches_and_a_switch_set_on_purpose_stays():
    five = ModelParams(1.0, 0.1, 0.25)
    assert (five.backlash, five.free_damping) == ("time-varying", "off")
    assert (five.replace(model="traditional").backlash,
            five.replace(model="traditional").free_damping) == ("constant", "on")
    mixed = ModelParams(1.0, 0.1, 0.25, model="traditional", free_damping="off")
    assert (mixed.backlash, mixed.free_damping) == ("constant", "off")
    assert mixed.replace(omega=2.0).free_damping == "off"
    published = ModelParams(1.0, 0.1, 0.25, model="published")
    assert (published.backlash, published.free_damping, published.preset) == (
        "constant", "on", "paper")
    assert published == ModelParams(1.0, 0.1, 0.25, model="published", backlash="constant")
    assert five.preset == "piecewise" and published.replace(model="five-state") == five
    assert ModelParams(1.0, 0.1, 0.25, model="published", preset="piecewise").preset == (
        "piecewise")


def test_the_switches_run_through_every_command_and_are_in_every_file(tmp_path, capsys):
    switches = ["--model", "published", "--backlash", "constant", "--backlash-value",
                "0.85", "--free-damping", "off"]
    commands = {
        "t.h5": ["trajectory", "--omega", "1.2", "--F", "0.1", "--eps", "0.25"],
        "s.h5": ["sweep", "--param", "omega", "--start", "1.0", "--stop", "1.4", "--num",
                 "4", "--F", "0.1", "--eps", "0.25", "--no-bifurcations"],
        "m.h5": ["map", "--x", "omega:1:1.4:3", "--y", "F:0.1:0.15:2", "--eps", "0.25",
                 "--counting", "events"],
    }
    for name, args in commands.items():
        code, _, err = run_cli(args + switches + SHORT + ["--out", str(tmp_path / name)],
                                 capsys)
        assert code == 0, (args[0], err)
        params = LOADERS[args[0]].load(tmp_path / name).params
        assert (params.model, params.backlash, params.backlash_value, params.free_damping) == (
            "published", "constant", 0.85, "off"), name
    spec = tmp_path / "spec.toml"
    spec.write_text(f'[[job]]\nkind = "trajectory"\nout = "{tmp_path / "b.h5"}"\n'
                    'omega = 1.2\nF = 0.1\n'
                    'eps = 0.25\nmodel = "published"\nbacklash = "constant"\n'
                    'backlash_value = 0.85\nfree_damping = "off"\ntransient = 100\n'
                    'record = 64\n')
    code, _, err = run_cli(["batch", str(spec)], capsys)
    assert code == 0, err
    with h5py.File(tmp_path / "b.h5", "r") as f, h5py.File(tmp_path / "t.h5", "r") as g:
        np.testing.assert_array_equal(f["poincare/x"][()], g["poincare/x"][()])


@pytest.mark.parametrize("args, words", [
    (["--backlash-value", "0.8"], "backlash_value = 0.8 needs a constant backlash"),
    (["--backlash", "wobbly"], "wobbly"),
    (["--free-damping", "yes"], "yes"),
    (["--backlash", "constant", "--backlash-value", "-1"], "backlash_value must be >= 0"),
])
def test_a_bad_switch_is_one_line_naming_it(args, words, tmp_path, capsys):
    out = tmp_path / "t.h5"
    code, _, err = run_cli(["trajectory", "--omega", "1", "--F", "0.1", "--eps", "0.25",
                            "--out", str(out)] + args, capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and words in lines[0], err
    assert not out.exists()


def test_a_file_of_an_earlier_version_reads_with_its_models_switches():
    """Before the switches, files stored ``backlash`` as the traditional model's b (a
    number, for five-state runs too) and no ``free_damping``."""
    attrs = {f: v for f, v in ModelParams(1.0, 0.1, 0.25).to_dict().items()
             if f not in ("backlash", "backlash_value", "free_damping")}
    numerics = tg.Numerics().to_dict()
    old_five = {**attrs, **numerics, "backlash": 0.8305012}
    old_traditional = {**old_five, "model": "traditional", "backlash": 0.8}
    five, _ = model_and_numerics(old_five)
    traditional, _ = model_and_numerics(old_traditional)
    assert five == ModelParams(1.0, 0.1, 0.25)
    assert traditional == ModelParams(1.0, 0.1, 0.25, model="traditional", backlash_value=0.8)


def test_the_published_model_is_its_definition_in_full(tmp_path, capsys):
    """`--model published` runs the paper tables with a constant backlash and damping
    always on (docs/PAPER.md): the same trajectory as those options given one by one."""
    common = ["trajectory", "--omega", "1.75", "--F", "0.13", "--eps", "0.25"] + SHORT
    runs = {"named": ["--model", "published"],
            "spelled": ["--preset", "paper", "--backlash", "constant", "--free-damping", "on"]}
    lines = {}
    for name, args in runs.items():
        code, out, err = run_cli(common + args + ["--out", str(tmp_path / f"{name}.h5")],
                                 capsys)
        assert code == 0, err
        lines[name] = out
    assert lines["named"] == lines["spelled"].replace("spelled", "named")
    with h5py.File(tmp_path / "named.h5", "r") as a, h5py.File(tmp_path / "spelled.h5") as b:
        np.testing.assert_array_equal(a["poincare/x"][()], b["poincare/x"][()])
        assert a.attrs["preset"] == "paper" and a.attrs["model"] == "published"
