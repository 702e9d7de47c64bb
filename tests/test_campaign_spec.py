"""Bad campaign files get one-line errors naming the field and the reason; the CLI exits 2 and
creates no folder."""

from __future__ import annotations

import pytest

from aeromanip.campaign.spec import load_spec, spec_from_stored, spec_to_document
from aeromanip.cli.main import main
from aeromanip.config.loader import ConfigError
from campaign_helpers import write_spec

U = 'dist = "uniform"\nlow = 0.1\nhigh = 0.5\n'

BAD = [
    ('[[vary]]\nfield = "body.nass"\n' + U, "unknown key 'nass'"),
    ('[[vary]]\nfield = "body"\n' + U, "is a section"),
    ('[[vary]]\nfield = "body.mass"\ndist = "gauss"\n', "dist = 'gauss': must be one of uniform, normal, choice"),
    ('[[vary]]\nfield = "body.mass"\ndist = "uniform"\nlow = 0.5\nhigh = 0.1\n', "needs low < high"),
    ('[[vary]]\nfield = "body.mass"\ndist = "uniform"\nlow = 0.5\n', "needs high"),
    ('[[vary]]\nfield = "body.mass"\ndist = "normal"\nmean = 0.0\nstd = -1.0\n', "std = -1.0: must be >= 0"),
    ('[[vary]]\nfield = "body.mass"\ndist = "normal"\nmean = 0.0\nstd = 1.0\nclip = [1.0, -1.0]\n', "needs lo < hi"),
    ('[[vary]]\nfield = "body.mass"\ndist = "uniform"\nlow = 0.1\nhigh = 0.5\nclip = [0, 1]\n', "does not take clip"),
    ('[[vary]]\nfield = "body.mass"\ndist = "choice"\n', "needs values = [...]"),
    ('[[vary]]\nfield = "body.mass"\ndist = "choice"\nvalues = [1.0, "x"]\n', "'x' is not a float"),
    ('[[vary]]\nfield = "body.mass"\ndist = "choice"\nvalues = [1.0, 2.0]\nweights = [1.0]\n', "weights = [1.0]"),
    ('[[vary]]\nfield = "body.mass"\n' + U + 'mode = "scaled"\n', "mode = 'scaled': must be one of"),
    ('[[vary]]\nfield = "body.mass"\n' + U + 'target = "both"\nfoo = 1\n', "vary[0].foo = 1: unknown key"),
    ('[[vary]]\nfield = "control.attitude.k1[0]"\n' + U + 'target = "plant"\n', "control.* is the controller's own"),
    ('[[vary]]\nfield = "sensors.gyro"\n' + U + 'target = "controller"\n', "sensors describes the world"),
    ('[[vary]]\nfield = "simulation.dt"\n' + U, "same for every run"),
    ('[[vary]]\nfield = "wind.mean"\n' + U, "vary one element, e.g. wind.mean[0]"),
    ('[[vary]]\nfield = "wind.mean[3]"\n' + U, "index 3 is out of range"),
    ('[[vary]]\nfield = "rotors.spin[0]"\n' + U, "draws numbers, the field is int"),
    ('[[vary]]\nfield = "scenario.arm.elbow"\n' + U + 'mode = "relative"\n', "needs a numeric field"),
    ('[[vary]]\nfield = "scenario.name"\ndist = "choice"\nvalues = ["a"]\n', "the scenario's name cannot vary"),
    ('[[vary]]\nfield = "load.mass"\n' + U + '[[vary]]\nfield = "load.mass"\n' + U, "varied twice for the plant"),
    ('[[vary]]\nfield = "body.inertia"\n' + U + 'mode = "relative"\n[[vary]]\nfield = "body.inertia[0][0]"\n' + U,
     "overlaps"),
    ('[[vary]]\nfield = "mass"\n' + U, "unknown section 'mass'"),
    ('[[vary]]\nfield = "body.mass"\n' + U + '[[vary]]\nfield = "body.mass"\n' + U + 'target = "both"\n',
     "varied twice for the plant"),
    ('[[vary]]\nfield = "wind.gust_sigma"\n' + U + 'mode = "relative"\n', "on a nominal value of 0 never changes"),
    ('[[vary]]\nfield = "control.controller"\ndist = "choice"\nvalues = ["pd"]\n', "the campaign's 'controllers'"),
    ('[[vary]]\nfield = "scenario.arm.reach_duration"\n' + U + 'target = "plant"\n', "is the task, known to both"),
    ('[[vary]]\nfield = "load.mass"\ndist = "choice"\nvalues = [1.0, 2.0]\nweights = [1e308, 1e308]\n',
     "weights = [1e+308, 1e+308]"),
    ('[[vary]]\nfield = "body.mass[0]"\n' + U, "cannot index a single value"),
]


@pytest.mark.parametrize(("body", "message"), BAD)
def test_bad_vary_is_one_line_naming_the_field(tmp_path, body, message):
    with pytest.raises(ConfigError) as exc:
        load_spec(write_spec(tmp_path, body))
    text = str(exc.value)
    assert message in text
    assert "\n" not in text
    assert "vary[" in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('plant = "mujoco"', "campaign.plant = 'mujoco': must be one of paper, full"),
        ("colour = 1", "campaign.colour = 1: unknown key"),
        ("[success]\nmax_tilt_deg = -3.0", "campaign.success.max_tilt_deg = -3.0: must be > 0 deg"),
        ('set = ["body.mass=-1"]', "body.mass = -1.0: must be > 0 kg"),
        ('config = "nowhere.toml"', "config file"),
        ('[output]\nformat = "xlsx"', "campaign.output.format = 'xlsx': must be one of auto, parquet, csv"),
        ("[output]\ntrajectory_rate = 300.0", "trajectory_rate = 300: must divide the physics rate 1000 Hz"),
        ("[output]\ntrajectory_rate = 2000.0", "trajectory_rate = 2000: exceeds the physics rate 1000 Hz"),
    ],
)
def test_bad_campaign_fields(tmp_path, extra, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace("[", r"\[")):
        load_spec(write_spec(tmp_path, "", extra=extra))


def test_bad_top_level_values(tmp_path):
    for runs, msg in ((0, "campaign.runs = 0: must be > 0"), (2.5, "campaign.runs = 2.5: expected an integer")):
        with pytest.raises(ConfigError, match=msg):
            load_spec(write_spec(tmp_path, "", runs=runs))
    with pytest.raises(ConfigError, match="'lqr' is unknown"):
        load_spec(write_spec(tmp_path, "", controllers=("backstepping", "lqr")))
    with pytest.raises(ConfigError, match="listed twice"):
        load_spec(write_spec(tmp_path, "", controllers=("pd", "pd")))
    with pytest.raises(ConfigError, match="campaign file '.*missing.toml': not found"):
        load_spec(tmp_path / "missing.toml")
    p = write_spec(tmp_path, "")
    p.write_text(p.read_text() + "\n[[vary]\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_spec(p)


def test_trajectories_that_would_not_fit_in_memory_are_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"a chunk of 2000 runs would hold .* GiB of trajectories"):
        load_spec(write_spec(tmp_path, "", chunk_size=2000, extra="[output]\ntrajectory_rate = 1000.0"))


def test_sides_that_never_meet_do_not_overlap(tmp_path):
    spec = load_spec(write_spec(tmp_path, '[[vary]]\nfield = "body.inertia"\n' + U + 'mode = "relative"\n'
                                          '[[vary]]\nfield = "body.inertia[0][0]"\n' + U + 'target = "controller"\n'))
    assert [v.sides for v in spec.varies] == [("plant",), ("controller",)]


def test_end_effector_success_needs_a_reach(tmp_path):
    p = tmp_path / "spec.toml"
    p.write_text('name = "h"\nscenario = "hover"\ncontrollers = ["pd"]\nruns = 2\nseed = 0\n'
                 "[success]\nmax_ee_error = 0.02\n")
    with pytest.raises(ConfigError, match="success.max_ee_error = 0.02: scenario 'hover' has no reach"):
        load_spec(p)


def test_grasp_success_needs_an_object(tmp_path):
    p = tmp_path / "spec.toml"
    p.write_text('name = "h"\nscenario = "hover"\ncontrollers = ["pd"]\nruns = 2\nseed = 0\n[success]\ngrasp = true\n')
    with pytest.raises(ConfigError, match="success.grasp = true: scenario 'hover' has no object"):
        load_spec(p)


def test_cli_bad_spec_exits_2_with_one_line_and_no_folder(tmp_path, capsys):
    spec = write_spec(tmp_path, '[[vary]]\nfield = "body.nass"\n' + U)
    out = tmp_path / "out"
    assert main(["campaign", "run", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("aeromanip campaign run: error: vary[0] (body.nass): unknown key 'nass'")
    assert "\n" not in err and "Traceback" not in err
    assert not out.exists()
    assert not any(p.name.startswith(".tmp-") for p in tmp_path.iterdir())


def test_cli_refuses_folders_it_must_not_touch(tmp_path, capsys):
    spec = write_spec(tmp_path, "")
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "thesis.tex").write_text("precious")
    assert main(["campaign", "run", str(spec), "--out", str(busy)]) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    assert main(["campaign", "resume", str(tmp_path / "nothing")]) == 2
    assert "campaign '" in capsys.readouterr().err
    assert main(["campaign", "resume", str(busy)]) == 2
    assert "not a campaign folder" in capsys.readouterr().err
    assert main(["campaign", "run", str(spec), "--out", str(tmp_path / "o"), "--scheduler", "local"]) == 2
    assert "--scheduler: only with --executor dask" in capsys.readouterr().err
    assert (busy / "thesis.tex").read_text() == "precious"


def test_stored_spec_round_trips(tmp_path):
    from campaign_helpers import MISMATCH

    spec = load_spec(write_spec(tmp_path, MISMATCH))
    import json

    again = spec_from_stored(json.loads(json.dumps(spec_to_document(spec))))
    assert again == spec


def test_dask_without_distributed_is_refused_before_any_folder(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "distributed" else real(name, *a))
    spec = write_spec(tmp_path, "")
    out = tmp_path / "out"
    assert main(["campaign", "run", str(spec), "--out", str(out), "--executor", "dask"]) == 2
    assert "needs dask's distributed package" in capsys.readouterr().err
    assert not out.exists()
