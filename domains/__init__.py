"""Environment adapters, installed as ``kintsugi.domains.<name>`` and found by name through the registry."""
