"""Check that every rosdep key of package.xml resolves on Ubuntu 24.04 (noble), offline.

    python scripts/check_rosdep_keys.py [--snapshot test/data/rosdistro_snapshot.yaml]

Resolution follows rosdep's rules for the 'ubuntu' entry of a key: a list (apt), a
'pip' mapping, or a mapping by codename ('noble', else '*'; null = no rule). Keys come
from the rosdistro snapshot in the tests plus this repository's rosdep/*.yaml; ROS
packages must be in the snapshot's Jazzy package list. Prints one line per key that
does not resolve and exits 1 if there is any. A real check needs network access:
``rosdep install --from-paths . --ignore-src --simulate --os ubuntu:noble``.
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
DEPEND_TAGS = ("depend", "exec_depend", "build_depend", "test_depend", "buildtool_depend")


def package_keys(package_xml: Path) -> list[str]:
    """Every dependency key of ``package_xml``, in file order."""
    root = ET.parse(package_xml).getroot()
    return [e.text.strip() for tag in DEPEND_TAGS for e in root.iter(tag) if e.text]


def resolve(rule: Any, codename: str = "noble") -> str | None:
    """'apt: ...' / 'pip: ...' for the 'ubuntu' entry of a rule, or None without a rule."""
    if not isinstance(rule, Mapping) or "ubuntu" not in rule:
        return None
    entry = rule["ubuntu"]
    if isinstance(entry, Mapping) and not ({"pip", "apt", "packages"} & set(entry)):
        entry = entry.get(codename, entry.get("*"))
    if entry is None:
        return None
    if isinstance(entry, list):
        return "apt: " + " ".join(entry)
    if isinstance(entry, Mapping) and "pip" in entry:
        pip = entry["pip"]
        packages = pip.get("packages", []) if isinstance(pip, Mapping) else pip
        return "pip: " + " ".join(packages)
    if isinstance(entry, Mapping) and "packages" in entry:
        return "apt: " + " ".join(entry["packages"])
    return None


def unresolved(package_xml: Path, snapshot: Path, extra_rules: list[Path]) -> dict[str, str]:
    """Key -> why it does not resolve, for every key of ``package_xml`` that does not."""
    data = yaml.safe_load(snapshot.read_text())
    ros_packages = set(data["ros_packages"])
    rules: dict[str, Any] = dict(data["python_yaml"])
    for path in extra_rules:
        rules.update(yaml.safe_load(path.read_text()) or {})
    missing: dict[str, str] = {}
    for key in package_keys(package_xml):
        if key in ros_packages:
            continue
        if key not in rules:
            missing[key] = "no rosdep definition (not a Jazzy package, no rule)"
        elif resolve(rules[key]) is None:
            missing[key] = "no rule for ubuntu noble"
    return missing


def main(argv: list[str] | None = None) -> int:
    """Print the keys that do not resolve; 1 if any."""
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--package-xml", type=Path, default=ROOT / "package.xml", help="package manifest"
    )
    parser.add_argument(
        "--snapshot",
        type=Path,
        default=ROOT / "test" / "data" / "rosdistro_snapshot.yaml",
        help="rosdistro snapshot: the rules of the keys used, the Jazzy package names",
    )
    args = parser.parse_args(argv)
    missing = unresolved(args.package_xml, args.snapshot, sorted((ROOT / "rosdep").glob("*.yaml")))
    for key, why in missing.items():
        print(f"{key}: {why}")
    if not missing:
        print(f"all {len(package_keys(args.package_xml))} keys resolve on ubuntu:noble")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
