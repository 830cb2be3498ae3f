"""Controllers as plug-ins: specs, parameters, loading, validation and reproduction by hash."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from lasertwin.control import plugins
from lasertwin.control.builtin import AdaptiveController, FixedIntensityController, PIController
from lasertwin.exceptions import ControllerLoadError, ParameterError

GOOD = '''
class Bang:
    """On/off: full light below the reference, none above."""

    def __init__(self, high_w_per_m2=5.0e4, low_w_per_m2=0.0):
        self.high = high_w_per_m2
        self.low = low_w_per_m2

    def reset(self):
        pass

    def update(self, measurement, limits):
        return self.high if measurement.t_peak_c < measurement.reference_c else self.low

    def state(self):
        return {}
'''


@pytest.fixture()
def plugin_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "my_ctrl.py"
    path.write_text(GOOD, encoding="utf-8")
    return path


def test_spec_kinds():
    assert plugins.parse_spec("adaptive") == ("builtin", "adaptive", "")
    assert plugins.parse_spec("ctrl/my.py:Law") == ("file", "ctrl/my.py", "Law")
    assert plugins.parse_spec("my.py:Law") == ("file", "my.py", "Law")
    assert plugins.parse_spec("pkg.mod:Law") == ("module", "pkg.mod", "Law")
    for bad in ("", "adaptiv", "x.py", "x.py:", "x.py:1Law", "pkg..mod:Law", 3):
        with pytest.raises(ParameterError, match="controller="):
            plugins.parse_spec(bad)


def test_params_from_pairs_and_toml(tmp_path):
    toml = tmp_path / "p.toml"
    toml.write_text('kp = 1.5\ngains = [1, 2, 3]\nname = "x"\n', encoding="utf-8")
    got = plugins.parse_params([str(toml), "kp=2", "flag=true", "word=hello"])
    assert got == (("flag", True), ("gains", (1, 2, 3)), ("kp", 2), ("name", "x"), ("word", "hello"))
    assert hash(got) is not None  # frozen configs stay hashable
    assert json.loads(json.dumps(plugins.params_dict(got)))["gains"] == [1, 2, 3]
    nested = tmp_path / "n.toml"
    nested.write_text("[table]\na = 1\n", encoding="utf-8")
    with pytest.raises(ControllerLoadError, match="tables are not allowed") as err:
        plugins.parse_params(str(nested))
    assert err.value.reason == "params"
    with pytest.raises(ControllerLoadError, match="neither key=value nor an existing TOML file"):
        plugins.parse_params(["missing.toml"])
    with pytest.raises(ParameterError, match="controller_params.x"):
        plugins.normalise_params({"x": {"a": 1}})


def test_builtins_with_parameter_overrides():
    assert isinstance(plugins.build("adaptive"), AdaptiveController)
    pi = plugins.build("pi", {"kp_w_per_m2_k": 2000.0})
    assert isinstance(pi, PIController) and pi.config.kp_w_per_m2_k == 2000.0
    fixed = plugins.build("fixed", {"intensity_w_per_m2": 1.0e4})
    assert isinstance(fixed, FixedIntensityController) and fixed.intensity_w_per_m2 == 1.0e4
    with pytest.raises(ControllerLoadError, match="dead_zone_k") as err:
        plugins.build("adaptive", {"dead_zone_k": -1.0})
    assert err.value.reason == "params"
    with pytest.raises(ControllerLoadError, match="intensity_w_per_m2 only"):
        plugins.build("fixed", {"kp": 1.0})
    assert plugins.resolve("adaptive").sha256 is None


def test_file_plugin_resolves_with_hash(plugin_file):
    desc = plugins.resolve("my_ctrl.py:Bang", {"high_w_per_m2": 4.0e4})
    assert desc.sha256 == plugins.source_sha256(plugin_file) and len(desc.sha256) == 64
    ctrl = plugins.build(desc)
    assert ctrl.high == 4.0e4
    meta = plugins.describe(desc)
    assert meta["source"] == str(plugin_file) and meta["params"] == {"high_w_per_m2": 4.0e4}
    assert plugins.from_description(json.loads(json.dumps(meta))) == desc


def test_changed_or_missing_file_is_refused_on_reload(plugin_file):
    desc = plugins.resolve("my_ctrl.py:Bang")
    meta = plugins.describe(desc)
    plugin_file.write_text(GOOD.replace("5.0e4", "6.0e4"), encoding="utf-8")
    with pytest.raises(ControllerLoadError, match="source file changed since it was recorded") as err:
        plugins.from_description(meta)
    assert err.value.reason == "hash-mismatch"
    with pytest.raises(ControllerLoadError, match="changed"):
        plugins.build(desc)
    plugin_file.unlink()
    with pytest.raises(ControllerLoadError, match="not found") as err:
        plugins.from_description(meta)
    assert err.value.reason == "file-missing"


@pytest.mark.parametrize(
    "source, spec, reason, text",
    [
        (None, "nope.py:Bang", "file-missing", "not found"),
        (GOOD, "my_ctrl.py:Bong", "class-missing", "no class 'Bong'.*Bang"),
        (GOOD.replace("def update", "def updat"), "my_ctrl.py:Bang", "not-a-controller", r"lacks update\(\)"),
        ("raise RuntimeError('boom')\n", "my_ctrl.py:Bang", "import", "RuntimeError: boom"),
        (GOOD, "nosuch_pkg_xyz.mod:Bang", "file-missing", "cannot be imported"),
        (GOOD.replace("else self.low", "else float('nan')"), "my_ctrl.py:Bang", "probe", "not a finite"),
    ],
)
def test_bad_plugins_get_one_line_typed_errors(tmp_path, monkeypatch, source, spec, reason, text):
    monkeypatch.chdir(tmp_path)
    if source is not None:
        (tmp_path / "my_ctrl.py").write_text(source, encoding="utf-8")
    with pytest.raises(ControllerLoadError, match=text) as err:
        plugins.resolve(spec)
    assert err.value.reason == reason
    assert "\n" not in str(err.value)


def test_bad_constructor_parameters(plugin_file):
    with pytest.raises(ControllerLoadError, match="unexpected keyword") as err:
        plugins.resolve("my_ctrl.py:Bang", {"gain": 1.0})
    assert err.value.reason == "params"


def test_spec_of_a_class():
    assert plugins.spec_of(PIController) == "lasertwin.control.builtin:PIController"
    with pytest.raises(ParameterError):
        plugins.spec_of(PIController())


def test_script_guard_does_not_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.py").write_text(GOOD + textwrap.dedent('''
        if __name__ == "__main__":
            raise SystemExit("ran the script")
    '''), encoding="utf-8")
    assert plugins.resolve("s.py:Bang").kind == "file"


def test_a_file_controller_runs_through_the_study_and_its_results_carry_its_hash(plugin_file, tmp_path):
    from lasertwin.apps.study import StudyConfig, rerun_trial, run_study
    from lasertwin.tasks.spot import Profile
    from lasertwin.apps.trial import SpotTaskConfig, TrialConfig
    from lasertwin.bench.config import BenchConfig

    template = TrialConfig(bench=BenchConfig(fidelity="fast"),
                           task=SpotTaskConfig(Profile(target_c=30.0, ramp_s=0.1, hold_s=0.2)))
    study = StudyConfig(tissues=("bone",), trials=1, controller="my_ctrl.py:Bang",
                        controller_params={"high_w_per_m2": 3.0e4}, template=template)
    out = tmp_path / "study"
    outcome = run_study(study, out, workers=1, progress=False, record="none")
    digest = plugins.source_sha256(plugin_file)
    assert outcome.summary["study"]["controller_sha256"] == digest
    meta = json.loads((out / "trials" / "bone_0.json").read_text(encoding="utf-8"))
    assert meta["controller"]["sha256"] == digest and meta["controller"]["params"] == {"high_w_per_m2": 3.0e4}
    assert meta["config"]["controller"]["sha256"] == digest
    again, first = rerun_trial(meta).metrics, outcome.results[0][1].metrics
    assert again.keys() == first.keys() and all(np.array_equal(again[k], first[k], equal_nan=True) for k in first)
    plugin_file.write_text(GOOD + "\n# edited\n", encoding="utf-8")
    with pytest.raises(ControllerLoadError, match="source file changed") as err:
        rerun_trial(meta)
    assert err.value.reason == "hash-mismatch"


@pytest.mark.parametrize("spec, text", [("nope.py:Bang", "not found"), ("my_ctrl.py:Bong", "no class 'Bong'"),
                                         ("lasertwin.control.builtin:ControllerInput", r"lacks update\(\)")])
def test_the_cli_refuses_a_bad_controller_before_any_trial(plugin_file, tmp_path, capsys, spec, text):
    import re

    from lasertwin.apps.cli import main

    out = tmp_path / "out"
    code = main(["study", "--tissue", "bone", "--trials", "1", "--controller", spec, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 3 and re.search(text, err) and len(err.splitlines()) == 1
    assert not (out / "trials").exists()
