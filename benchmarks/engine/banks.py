"""The bank options the engine benchmarks share, and the episodes they select."""

from __future__ import annotations

import argparse

from kintsugi.registry import get_domain


def add_bank_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--domain", required=True)
    ap.add_argument("--bank", required=True)
    ap.add_argument("--split")
    ap.add_argument("--episodes", type=int)
    ap.add_argument("--limit", type=int)


def bank_specs(args: argparse.Namespace):
    """(domain, the bank's episodes (at most ``--limit``), the bank options given)."""
    domain = get_domain(args.domain)
    kw = {k: v for k, v in (("split", args.split), ("episodes", args.episodes)) if v is not None}
    specs = domain.episodes(args.bank, **kw)
    if args.limit:
        specs = specs[: args.limit]
    return domain, specs, kw
