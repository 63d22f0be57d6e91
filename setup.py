"""Package layout only; all metadata lives in pyproject.toml.

domains/, harness/ and grammar/ sit at the top level of the repository but are
installed inside the kintsugi namespace (kintsugi.domains, kintsugi.harness,
kintsugi.grammar), so nothing with a generic name lands in site-packages.
"""

from setuptools import find_packages, setup

ROOTS = {
    "kintsugi": "kintsugi",
    "kintsugi.domains": "domains",
    "kintsugi.harness": "harness",
    "kintsugi.grammar": "grammar",
}

packages: list[str] = []
package_dir: dict[str, str] = {}
for name, folder in ROOTS.items():
    packages.append(name)
    package_dir[name] = folder
    for sub in find_packages(folder):
        packages.append(f"{name}.{sub}")
        package_dir[f"{name}.{sub}"] = f"{folder}/{sub.replace('.', '/')}"

setup(
    packages=packages,
    package_dir=package_dir,
    package_data={"kintsugi.grammar": ["*.lark"], "kintsugi.domains": ["*/*.kb", "*/*.md", "*/data/*", "*/*/*.kb", "*/*/*.md"]},
    include_package_data=False,
)
