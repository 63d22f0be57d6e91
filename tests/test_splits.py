"""Splits are part of the domain contract; tuning on held-out data takes --allow-heldout."""

from __future__ import annotations

import pytest

from kintsugi.cli import main
from kintsugi.domain import SPLIT_KINDS, BankOptions, Split
from kintsugi.registry import domain_names, get_domain
from kintsugi.verifier import Bank, HeldoutRefused, Verifier


@pytest.mark.parametrize("name", domain_names())
def test_every_domain_declares_typed_splits(name):
    domain = get_domain(name)
    splits = domain.splits()
    assert splits, name
    for key, split in splits.items():
        assert isinstance(split, Split) and split.name == key and split.kind in SPLIT_KINDS


def test_split_and_bank_options_validate():
    with pytest.raises(ValueError, match="kind must be one of"):
        Split("x", "test")
    with pytest.raises(ValueError, match="episodes must be a positive integer"):
        BankOptions(episodes=0)
    assert BankOptions(split="heldout", episodes=2, limit=3).domain_kwargs() == {"split": "heldout", "episodes": 2}


@pytest.mark.parametrize(
    "domain, bank, options, split, heldout",
    [
        ("kitchen", "dev", {}, "dev", False),
        ("kitchen", "smoke", {}, "dev", False),
        ("kitchen", "heldout", {}, "heldout", True),
        ("kitchen", "seed:990-1001", {}, "heldout", True),  # a range reaching held-out seeds is held out
        ("metaworld", "mt10", {}, "train", False),
        ("metaworld", "reach-v3", {"split": "heldout"}, "heldout", True),
        ("textcraft", "agenteval", {}, "test", True),
        ("textcraft", "seed:0-9", {}, "seeds", False),
    ],
)
def test_banks_say_which_split_they_belong_to(domain, bank, options, split, heldout):
    d = get_domain(domain)
    assert d.split_of(bank, BankOptions(**options)) == split
    assert d.is_heldout(bank, BankOptions(**options)) is heldout


def test_bank_passes_typed_options_to_the_domain():
    # Bank.specs could not pass MetaWorld's split before options were typed
    specs = Bank("metaworld", "reach-v3", options=BankOptions(split="heldout", episodes=2)).specs()
    assert [s.seed for s in specs] == [10000, 10001]
    assert [s.seed for s in Bank("metaworld", "reach-v3", 1, BankOptions(episodes=3)).specs()] == [0]


def test_verifier_refuses_heldout_focus_or_protect_unless_allowed():
    with pytest.raises(HeldoutRefused, match="held-out split 'heldout'.*--allow-heldout"):
        Verifier("kitchen", Bank("kitchen", "heldout"), Bank("kitchen", "smoke"))
    with pytest.raises(HeldoutRefused, match="protect bank 'heldout'"):
        Verifier("kitchen", Bank("kitchen", "smoke"), Bank("kitchen", "heldout"))
    v = Verifier("kitchen", Bank("kitchen", "heldout"), Bank("kitchen", "smoke"), allow_heldout=True)
    assert v.allow_heldout


def test_cli_gate_and_evolve_refuse_heldout_with_exit_5_and_write_nothing(tmp_path, capsys):
    kb = "kb/examples/kitchen.kb"
    rc = main(["verify", "--domain", "kitchen", "--kb", kb, "--candidate", kb, "--focus", "heldout", "--protect", "smoke"])
    assert rc == 5 and "--allow-heldout" in capsys.readouterr().err
    run_dir = tmp_path / "evolve"
    rc = main(["evolve", "--domain", "kitchen", "--kb", kb, "--editor", "replay:kb/examples/kitchen_coldstart.jsonl",
               "--focus", "smoke", "--protect", "heldout", "--run-dir", str(run_dir)])
    assert rc == 5 and "protect bank 'heldout'" in capsys.readouterr().err
    assert not run_dir.exists()
    rc = main(["evolve", "--domain", "metaworld", "--kb", "kb/metaworld/metaworld.kb", "--editor", "replay:kb/examples/kitchen_coldstart.jsonl",
               "--focus", "reach-v3", "--protect", "reach-v3", "--split", "heldout", "--run-dir", str(run_dir)])
    assert rc == 5 and "held-out split 'heldout'" in capsys.readouterr().err


# --- the shared train/held-out seed splits (MetaWorld, RoboSuite) -------------------------


def test_seed_splits_helper_builds_and_checks_train_heldout_ranges():
    from kintsugi.domain import SeedSplits
    from kintsugi.errors import DomainError

    s = SeedSplits(100)
    assert s.bases == {"train": 0, "heldout": 100}
    assert {n: (x.kind, x.heldout) for n, x in s.splits().items()} == {"train": ("train", False), "heldout": ("heldout", True)}
    assert s.check(None) == "train" and s.check("heldout") == "heldout"
    with pytest.raises(DomainError, match=r"unknown split 'test' \(splits: train, heldout\)"):
        s.check("test")
    assert s.seeds("heldout", 3, 50) == ("heldout", [100, 101, 102])
    assert s.seeds(None, None, 2) == ("train", [0, 1])
    with pytest.raises(DomainError, match=r"episodes per task must be in 1\.\.100, got 101"):
        s.seeds("train", 101, 5)
    assert [s.split_of_seed(x) for x in (0, 99, 100, 199, 5000)] == ["train", "train", "heldout", "heldout", "heldout"]
    assert "; note" in s.splits({"train": "note"})["train"].description
    with pytest.raises(ValueError, match="positive size"):
        SeedSplits(0)


@pytest.mark.parametrize("name", ["metaworld", "robosuite"])
def test_seed_split_domains_keep_their_task_modules_seed_ranges(name):
    # the shared helper must give exactly the seeds each domain's tasks module documents
    import importlib

    tasks = importlib.import_module(f"domains.{name}.tasks")
    d = get_domain(name)
    assert d.seed_splits.bases == tasks.SPLITS and d.seed_splits.size == tasks.SPLIT_SIZE
    for split in ("train", "heldout"):
        assert [d.seed_splits.seed(split, i) for i in (0, 1, tasks.SPLIT_SIZE - 1)] == [tasks.seed_of(split, i) for i in (0, 1, tasks.SPLIT_SIZE - 1)]


def test_metaworld_seeds_and_split_texts_unchanged():
    d = get_domain("metaworld")
    specs = d.episodes("reach-v3", split="heldout", episodes=3)
    assert [(s.episode_id, s.seed, s.params["split"]) for s in specs] == [
        ("reach-v3/heldout/10000", 10000, "heldout"), ("reach-v3/heldout/10001", 10001, "heldout"), ("reach-v3/heldout/10002", 10002, "heldout")]
    assert [s.seed for s in d.episodes("mt10")][:3] == [0, 1, 2] and len(d.episodes("mt10")) == 10 * 50
    assert {n: s.description for n, s in d.splits().items()} == {
        "train": "seeds 0..9999 of every task (--split train, the default)",
        "heldout": "seeds 10000..19999 of every task (--split heldout)",
    }
    from kintsugi.errors import DomainError

    with pytest.raises(DomainError, match="unknown split 'test'"):
        d.split_of("mt10", BankOptions(split="test"))
    with pytest.raises(DomainError, match="episodes per task must be in 1..10000"):
        d.episodes("mt10", episodes=10001)


def test_cli_domains_lists_train_and_heldout_for_robosuite(capsys):
    assert main(["domains"]) == 0
    lines = capsys.readouterr().out.splitlines()
    i = next(i for i, l in enumerate(lines) if l.startswith("robosuite:"))
    splits = lines[i + 1]
    assert splits.startswith("  splits: ")
    assert "train [train] seeds 0..9999 of every task" in splits
    assert "heldout [heldout] seeds 10000..19999 of every task" in splits
    assert "[dev]" not in splits


@pytest.mark.parametrize(
    "bank, split, expected",
    [
        ("single_arm", None, "train"),
        ("Lift", "train", "train"),
        ("core", "heldout", "heldout"),
        ("pick_place_can", "heldout", "heldout"),
        ("Lift@7", None, "train"),
        ("Lift@9999", None, "train"),
        ("Lift@10000", None, "heldout"),
        ("Lift@19999", "train", "heldout"),  # the seed decides, not --split
        ("Lift@123456", None, "heldout"),
    ],
)
def test_robosuite_banks_say_which_split_they_belong_to(bank, split, expected):
    d = get_domain("robosuite")
    assert d.split_of(bank, BankOptions(split=split)) == expected
    assert d.is_heldout(bank, BankOptions(split=split)) is (expected == "heldout")


def test_robosuite_split_of_rejects_unknown_splits_and_banks():
    from kintsugi.errors import DomainError

    d = get_domain("robosuite")
    with pytest.raises(DomainError, match="unknown split 'dev'"):
        d.split_of("Lift", BankOptions(split="dev"))
    with pytest.raises(DomainError, match="unknown robosuite bank"):
        d.split_of("NoSuchTask", BankOptions())
    with pytest.raises(DomainError, match="bad seed"):
        d.split_of("Lift@x", BankOptions())


def test_verifier_refuses_robosuite_heldout_and_accepts_train():
    # constructing a Verifier builds no environment: only the guard runs
    held = BankOptions(split="heldout")
    with pytest.raises(HeldoutRefused, match="focus bank 'Lift' of robosuite is on the held-out split 'heldout'"):
        Verifier("robosuite", Bank("robosuite", "Lift", options=held), Bank("robosuite", "core"))
    with pytest.raises(HeldoutRefused, match="protect bank 'core'"):
        Verifier("robosuite", Bank("robosuite", "Lift"), Bank("robosuite", "core", options=held))
    with pytest.raises(HeldoutRefused, match="protect bank 'Lift@10003'"):
        Verifier("robosuite", Bank("robosuite", "Lift@3"), Bank("robosuite", "Lift@10003"))
    v = Verifier("robosuite", Bank("robosuite", "Lift", options=BankOptions(split="train")), Bank("robosuite", "core"))
    assert not v.allow_heldout and not v.focus.heldout() and not v.protect.heldout()
    assert Verifier("robosuite", Bank("robosuite", "Lift", options=held), Bank("robosuite", "core", options=held), allow_heldout=True).allow_heldout


@pytest.mark.parametrize("command", ["verify", "evolve"])
def test_cli_refuses_robosuite_heldout_with_exit_5_and_writes_nothing(command, tmp_path, capsys):
    from kintsugi.errors import EXIT_DOMAIN_ERROR

    kb = "kb/robosuite/robosuite.kb"
    run_dir = tmp_path / "run"
    args = {
        "verify": ["verify", "--domain", "robosuite", "--kb", kb, "--candidate", kb],
        "evolve": ["evolve", "--domain", "robosuite", "--kb", kb, "--editor", "replay:kb/examples/kitchen_coldstart.jsonl", "--run-dir", str(run_dir)],
    }[command]
    rc = main(args + ["--focus", "Lift", "--protect", "Lift", "--split", "heldout"] if command == "evolve" else args + ["--focus", "Lift@10000", "--protect", "Lift"])
    err = capsys.readouterr().err
    assert rc == EXIT_DOMAIN_ERROR == 5 and "held-out split 'heldout'" in err and "--allow-heldout" in err
    assert not run_dir.exists()


@pytest.mark.skipif(__import__("importlib.util").util.find_spec("robosuite") is None, reason="robosuite not installed")
def test_robosuite_episodes_use_the_seeds_their_split_declares():
    # episodes() only checks that robosuite is installed; no environment is built
    d = get_domain("robosuite")
    held = d.episodes("Lift", split="heldout", episodes=3)
    assert [(s.episode_id, s.seed) for s in held] == [("lift/heldout/10000", 10000), ("lift/heldout/10001", 10001), ("lift/heldout/10002", 10002)]
    train = d.episodes("core", episodes=2)
    assert {s.seed for s in train} == {0, 1} and all(d.split_of("core") == s.params["split"] == "train" for s in train)
    (one,) = d.episodes("Lift@10005")
    assert one.seed == 10005 and d.split_of("Lift@10005") == "heldout"
