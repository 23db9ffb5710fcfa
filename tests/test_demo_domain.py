"""``make demo`` (tools/demo.py) and tools/scenario.py run on ROS_DOMAIN_ID when it is set, else on
their own default, and say which in one line; a value that is no domain id is refused, not replaced.
No DDS here: the scenario run is replaced by a recorder of its domain."""
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))
import demo  # noqa: E402  (tools/demo.py)
import scenario  # noqa: E402  (tools/scenario.py)


@pytest.fixture
def runs(monkeypatch, tmp_path):
    """The domain ids scenario.run is called with (each call then stops the tool, as a failed run)."""
    domains = []

    def fake_run(name, bag_dir, domain_id, *args, **kwargs):
        domains.append(domain_id)
        raise RuntimeError("not run in this test")

    monkeypatch.setattr(scenario, "run", fake_run)
    monkeypatch.chdir(tmp_path)
    return domains


@pytest.mark.parametrize("value, domain, line", [
    ("42", 42, "ROS_DOMAIN_ID=42 (from the environment)"),
    (" 7 ", 7, "ROS_DOMAIN_ID=7 (from the environment)"),
    ("", demo.DEFAULT_DOMAIN_ID, f"ROS_DOMAIN_ID={demo.DEFAULT_DOMAIN_ID} (this tool's default"),
    (None, demo.DEFAULT_DOMAIN_ID, f"ROS_DOMAIN_ID={demo.DEFAULT_DOMAIN_ID} (this tool's default"),
])
def test_demo_runs_on_the_environments_domain_and_says_so(monkeypatch, capsys, runs, value, domain, line):
    if value is None:
        monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    else:
        monkeypatch.setenv("ROS_DOMAIN_ID", value)
    assert demo.main([]) == 1  # the fake run's error
    out, err = capsys.readouterr()
    assert runs == [domain]
    assert out.splitlines()[0].startswith(f"demo: {line}")
    assert err == "demo: not run in this test\n"


@pytest.mark.parametrize("value", ["abc", "-1", "233", "4.5", "0x10"])
def test_a_value_that_is_no_domain_id_is_refused_in_one_line(monkeypatch, capsys, runs, value):
    monkeypatch.setenv("ROS_DOMAIN_ID", value)
    assert demo.main([]) == 1 and runs == []
    assert capsys.readouterr().err == f"demo: ROS_DOMAIN_ID={value!r} is not a domain id (an integer 0-232): " \
                                      "fix or unset it\n"


def test_scenario_takes_the_option_then_the_environment(monkeypatch, capsys, runs):
    monkeypatch.setenv("ROS_DOMAIN_ID", "43")
    assert scenario.main(["nominal", "-o", "bag"]) == 1
    assert scenario.main(["nominal", "-o", "bag", "--domain-id", "44"]) == 1
    assert runs == [43, 44]
    lines = capsys.readouterr().out.splitlines()
    assert lines == ["scenario: ROS_DOMAIN_ID=43 (from the environment)", "scenario: --domain-id 44"]
