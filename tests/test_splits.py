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
