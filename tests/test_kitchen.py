"""The kitchen example domain end to end, and layer ablation."""

from kintsugi.ablation import ablate
from kintsugi.checker import check
from kintsugi.engine import Engine
from kintsugi.registry import get_domain
from kintsugi.runner import run_bank, run_episode, summarize


def test_kitchen_dev_bank_is_solved(kitchen_engine):
    domain = get_domain("kitchen")
    recs = [run_episode(kitchen_engine, domain, s) for s in domain.episodes("dev")]
    s = summarize(recs)
    # success is the world's own check (KitchenWorld.won), not the KB's opinion
    assert s["solved"] == s["total"] == 60
    assert all(r.steps <= 30 for r in recs)


def test_parallel_run_matches_serial(root):
    domain = get_domain("kitchen")
    specs = domain.episodes("smoke")
    kb = str(root / "kb/examples/kitchen.kb")
    a = run_bank("kitchen", specs, kb, workers=1, progress=False)
    b = run_bank("kitchen", specs, kb, workers=2, progress=False)
    assert [(r.episode_id, r.success, r.steps) for r in a] == [(r.episode_id, r.success, r.steps) for r in b]


def test_removing_policy_layer_breaks_the_policy(kitchen_engine):
    domain = get_domain("kitchen")
    broken = Engine(check(ablate(kitchen_engine.kb, "L4")))
    recs = [run_episode(broken, domain, s) for s in domain.episodes("smoke")]
    assert summarize(recs)["solved"] == 0


def test_removing_spatial_priors_costs_steps(kitchen_engine):
    domain = get_domain("kitchen")
    specs = domain.episodes("dev")
    full = summarize([run_episode(kitchen_engine, domain, s) for s in specs])
    noprior = Engine(check(ablate(kitchen_engine.kb, keys=("L2.relation.likely_in",))))
    abl = summarize([run_episode(noprior, domain, s) for s in specs])
    assert abl["mean_steps"] is None or abl["solved"] < full["solved"] or abl["mean_steps"] > full["mean_steps"]
