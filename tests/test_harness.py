"""The editing loop: sandbox tools, replay and mock editors, the litellm client path."""

import json
import shutil
from pathlib import Path

import pytest

from kintsugi.gate import load_kb
from kintsugi.harness.editors import LiteLLMEditor, ReplayEditor, Round, make_editor
from kintsugi.harness.loop import evolve
from kintsugi.harness.sandbox import Sandbox
from kintsugi.ledger import Ledger

ROOT = Path(__file__).resolve().parents[1]
SCAFFOLD = ROOT / "kb/examples/kitchen_scaffold.kb"
GOOD_SCHEMA = {
    "op": "add_policy_schema",
    "layer": "L4",
    "key": "L4.rule.GrabTarget",
    "payload": "\n".join(
        [
            "rule OpenHere priority 95 when closed_here(R) do open(R).",
            "rule DepositAtGoal priority 90 when ready(O), goal(_, _, D), at(D) do put(O, D).",
            "rule TransportToGoal priority 80 when ready(O), goal(_, _, D) do go(D).",
            "rule GrabTarget priority 60 when target_seen(O, R), at(R) do take(O, R).",
            "rule GoToTarget priority 50 when target_seen(_, R), hands_free do go(R).",
            "rule SearchUnvisited priority 30 when unvisited(R) do go(R).",
        ]
    ),
    "rationale": "fetch and deliver",
}


def write_jsonl(path: Path, rows) -> Path:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def run(tmp_path, editor, rounds=6):
    return evolve("kitchen", SCAFFOLD, editor, focus="smoke", protect="seed:6-8", run_dir=tmp_path / "run", rounds=rounds, health="steps", smoke=1)


def test_sandbox_refuses_paths_outside_and_unknown_tools(tmp_path):
    box = Sandbox.create(tmp_path / "run", load_kb(SCAFFOLD), contract="raw x.\n", verify_command="kintsugi verify ...")
    handlers = {"run_verifier": lambda: "ok", "submit_diff": lambda **_: "x"}
    assert "kb kitchen_scaffold" in box.call("read_file", {"path": "kb/active.kb"}, handlers)
    for bad in ("../../etc/passwd", "/etc/passwd", "ledger.sqlite", "tool_log.jsonl", "kb/../../x", "context/../manifest.json"):
        out = box.call("read_file", {"path": bad}, handlers)
        assert out.startswith("refused"), bad
    assert box.call("delete_file", {"path": "kb/active.kb"}, handlers).startswith("refused")
    assert box.call("read_file", "not-an-object", handlers).startswith("refused")
    assert box.call("append_notes", {"text": "diagnosis: nothing fires"}, handlers) == "appended"
    log = [json.loads(l) for l in (tmp_path / "run/tool_log.jsonl").read_text().splitlines()]
    assert sum(1 for r in log if r.get("refused")) == 8
    assert "diagnosis: nothing fires" in (tmp_path / "run/notes.md").read_text()
    # the mirror holds the contracts, not the production KB of the domain
    names = {p.name for p in (tmp_path / "run/context").iterdir()}
    assert names == {"grammar.lark", "kbdiff.schema.json", "operations.md", "contract.kb", "vocabulary.md"}
    assert not any("rule " in p.read_text() for p in (tmp_path / "run/kb").iterdir())


def test_replay_cold_start_through_the_gate(tmp_path):
    proposals = write_jsonl(
        tmp_path / "p.jsonl",
        [
            {"op": "add_rule", "layer": "L4", "key": "L4.rule.SearchUnvisited", "payload": "rule SearchUnvisited priority 30 when unvisited(R) do go(R)."},
            {"raw": "not json at all"},
            GOOD_SCHEMA,
        ],
    )
    res = run(tmp_path, ReplayEditor(proposals))
    assert [r.decision for r in res.rounds] == ["verifier_rejected", "apply_failed", "kept"]
    assert res.final_focus == (2, 6)  # the two place tasks of the smoke bank
    ledger = Ledger(tmp_path / "run/ledger.sqlite")
    assert ledger.budget() == {**res.budget}
    assert res.budget["attempted"] == 3 and res.budget["accepted"] == 1
    for f in ("manifest.json", "budget.json", "final_kb.md", "success_vs_edits.png", "rounds.jsonl"):
        assert (tmp_path / "run" / f).exists(), f
    assert "## L4 policy rules" in (tmp_path / "run/final_kb.md").read_text()


def test_verifier_rejection_restores_kb_byte_for_byte(tmp_path):
    proposals = write_jsonl(tmp_path / "p.jsonl", [{"op": "add_rule", "layer": "L4", "key": "L4.rule.SearchUnvisited", "payload": "rule SearchUnvisited priority 30 when unvisited(R) do go(R)."}])
    box_kb = tmp_path / "run/kb/active.kb"
    res = run(tmp_path, ReplayEditor(proposals), rounds=1)
    assert res.rounds[0].decision == "verifier_rejected"
    from kintsugi.syntax import format_kb

    assert box_kb.read_text() == format_kb(load_kb(SCAFFOLD))


def mock_turns(*diffs, read=None):
    turns = []
    for d in diffs:
        turns.append({"content": "", "tool_calls": [{"name": "run_verifier", "arguments": {}}]})
        if read:
            turns.append({"content": "", "tool_calls": [{"name": "read_file", "arguments": {"path": read}}]})
        turns.append({"content": "diagnosis", "tool_calls": [{"name": "append_notes", "arguments": {"text": "L4: nothing fires"}}]})
        turns.append({"content": "", "tool_calls": [{"name": "submit_diff", "arguments": d if isinstance(d, str) else {"diff": d}}]})
    return turns


def test_mock_editor_good_and_malformed_proposals(tmp_path):
    bad = [
        '{"diff": {"op": "add_rule", "layer": "L4", "key": ',  # broken JSON in the tool call
        {"op": "add_rule", "layer": "L2", "key": "L4.rule.X", "payload": "rule X priority 1 when unvisited(R) do go(R)."},
        {"op": "add_rule", "layer": "L4", "key": "L4.rule.X", "payload": "rule X priority 1 when unvisited(R), N > 2 do go(R)."},
        {"op": "add_rule", "layer": "L4", "key": "L4.rule.X", "payload": "rule X priority 1 when nowhere(R) do go(R)."},
    ]
    editor = LiteLLMEditor("gpt-4o-mini", mock_turns=mock_turns(*bad, GOOD_SCHEMA))
    res = run(tmp_path, editor, rounds=6)
    assert [r.decision for r in res.rounds] == ["apply_failed"] * 4 + ["kept"]
    # every applier error was fed back to the editor in the next round's prompt
    prompts = [t[1]["content"] for t in editor.transcripts]
    assert "not valid JSON" in prompts[1]
    assert "not admitted on layer L2" in prompts[2]
    assert "unsafe-variable" in prompts[3]
    assert "undefined predicate nowhere/1" in prompts[4]
    # the verifier output reached the model as a tool result (data), with the failure summary
    tool_msgs = [m for m in editor.transcripts[0] if m["role"] == "tool"]
    assert "bank smoke: solved 0/6" in tool_msgs[0]["content"]
    acc = editor.accounting()
    assert acc["calls"] == 15 and acc["prompt_tokens"] > 0
    man = json.loads((tmp_path / "run/manifest.json").read_text())
    assert man["editor_accounting"]["calls"] == 15 and man["editor"] == "mock"


def test_mock_editor_escape_attempts_are_refused(tmp_path):
    turns = [
        {"content": "", "tool_calls": [{"name": "read_file", "arguments": {"path": "../../../kb/examples/kitchen.kb"}}]},
        {"content": "", "tool_calls": [{"name": "shell", "arguments": {"cmd": "cat /etc/passwd"}}]},
        {"content": "", "tool_calls": [{"name": "read_file", "arguments": {"path": "ledger.sqlite"}}]},
        {"content": "", "tool_calls": [{"name": "submit_diff", "arguments": {"diff": GOOD_SCHEMA}}]},
    ]
    editor = LiteLLMEditor("gpt-4o-mini", mock_turns=turns)
    res = run(tmp_path, editor, rounds=1)
    assert res.rounds[0].decision == "kept"
    tool_results = [m["content"] for m in editor.transcripts[0] if m["role"] == "tool"]
    assert len(tool_results) == 3 and all(r.startswith("refused") for r in tool_results)
    log = [json.loads(l) for l in (tmp_path / "run/tool_log.jsonl").read_text().splitlines()]
    assert [r["tool"] for r in log if r.get("refused")] == ["read_file", "shell", "read_file"]


def test_litellm_client_retries_with_backoff(monkeypatch):
    import litellm

    real = litellm.completion
    calls = {"n": 0}

    def flaky(**kw):
        calls["n"] += 1
        assert kw["timeout"] == 5 and kw["tools"]
        if calls["n"] < 3:
            raise litellm.exceptions.APIConnectionError(message="network down", llm_provider="openai", model=kw["model"])
        return real(**kw, mock_response="done")

    monkeypatch.setattr(litellm, "completion", flaky)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-not-sent")  # the editor checks for a key before any call
    editor = LiteLLMEditor("gpt-4o-mini", timeout=5, retries=3, backoff=0.01)
    resp = editor._complete([{"role": "user", "content": "hi"}])
    assert resp.choices[0].message.content == "done"
    assert editor.calls[-1]["attempts"] == 3


def test_litellm_client_gives_up_with_a_clear_error(monkeypatch):
    import litellm

    from kintsugi.harness.editors import EditorError

    def down(**kw):
        raise litellm.exceptions.APIConnectionError(message="network down", llm_provider="openai", model=kw["model"])

    monkeypatch.setattr(litellm, "completion", down)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-not-sent")
    editor = LiteLLMEditor("gpt-4o-mini", retries=1, backoff=0.01)
    with pytest.raises(EditorError) as e:
        editor._complete([{"role": "user", "content": "hi"}])
    assert "failed after 2 attempts" in str(e.value)


def test_make_editor_specs(tmp_path):
    p = write_jsonl(tmp_path / "p.jsonl", [GOOD_SCHEMA])
    assert isinstance(make_editor(f"replay:{p}"), ReplayEditor)
    assert make_editor("litellm:ollama/llama3").model == "ollama/llama3"
    with pytest.raises(Exception):
        make_editor("gpt-4o")


def test_no_submit_diff_within_the_turn_limit_is_said_so(tmp_path):
    editor = LiteLLMEditor("gpt-4o-mini", mock_turns=[{"content": "thinking"}] * 4, max_turns=2)
    res = run(tmp_path, editor, rounds=2)
    assert [r.decision for r in res.rounds] == ["apply_failed"] * 2
    p = Ledger(tmp_path / "run/ledger.sqlite").proposals()[0]
    assert p["diff"] == {"raw": "no diff submitted within the turn limit"} and p["message"].startswith("no KBDiff: no submit_diff call within the turn limit (2 model turns)")
    assert "no KBDiff" in editor.transcripts[1][1]["content"]  # the next round is told, not "not valid JSON"
