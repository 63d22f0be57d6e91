"""`kintsugi episodes`: every episode of a bank as its domain describes it."""

from __future__ import annotations

import json

import pytest

from kintsugi.cli import main
from kintsugi.domains.predicators import common as C


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_generic_domain_prints_its_specs(capsys):
    out = _json(capsys, ["episodes", "--domain", "kitchen", "--bank", "dev", "--json"])
    assert out["domain"] == "kitchen" and out["count"] == len(out["episodes"]) > 0
    e = out["episodes"][0]
    assert set(e) >= {"episode_id", "family", "seed", "horizon", "params"} and "tasks" not in out
    assert main(["episodes", "--domain", "kitchen", "--bank", "dev", "--limit", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and lines[0].startswith(e["episode_id"] + " ")


@pytest.mark.skipif(not C.fixture_seeds("cover"), reason="cover fixtures not available")
def test_cover_seed_bank_equals_the_fixture_key_by_key(capsys):
    seed = C.fixture_seeds("cover")[-1]
    fx = C.load_fixture("cover", seed)
    out = _json(capsys, ["episodes", "--domain", "cover", "--bank", f"seed:{seed}", "--json"])
    assert out["env"] == fx["env"] and out["seed"] == fx["seed"] == seed
    assert out["tasks"] == fx["tasks"] and out["init_atoms"] == fx["init_atoms"]
    for k, e in enumerate(out["episodes"]):
        assert e["task_idx"] == k and e["objects"] == fx["tasks"][k]["objects"] and e["init_atoms"] == fx["init_atoms"][k]


def test_json_to_a_file_and_the_train_bank(tmp_path, capsys):
    path = tmp_path / "eps.json"
    assert main(["episodes", "--domain", "cover", "--bank", "train:2", "--episodes", "3", "--json", str(path)]) == 0
    out = json.loads(path.read_text())
    assert out["count"] == 3 and [e["episode_id"] for e in out["episodes"]] == [f"cover/train/seed2/0{k}" for k in range(3)]


@pytest.mark.parametrize("argv", [["--domain", "cover", "--bank", "seed:x"], ["--domain", "cover", "--bank", "nope"], ["--domain", "no_such_domain", "--bank", "test"]])
def test_bad_banks_and_domains_exit_5(capsys, argv):
    assert main(["episodes", *argv]) == 5
    assert capsys.readouterr().err.strip()


@pytest.mark.skipif(not C.fixture_seeds("pybullet_cover"), reason="pybullet_cover fixture not available")
def test_pybullet_cover_tasks_carry_the_robot_joints(capsys):
    pytest.importorskip("pybullet")
    fx = C.load_fixture("pybullet_cover", 0)
    out = _json(capsys, ["episodes", "--domain", "pybullet_cover", "--bank", "seed:0", "--episodes", "5", "--json"])
    for task, ft, atoms, fa in zip(out["tasks"], fx["tasks"], out["init_atoms"], fx["init_atoms"]):
        assert list(task) == list(ft) == ["objects", "simulator_state", "goal"]
        assert task["objects"] == ft["objects"] and task["goal"] == ft["goal"] and atoms == fa
        assert len(task["simulator_state"]) == 9  # this IK's joints (README: not upstream's values)
