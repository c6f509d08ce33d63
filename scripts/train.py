"""Train a shipped point filter from its recipe in ``scripts/recipes.toml``.

    python scripts/train.py list                  # the recipes, one a line
    python scripts/train.py blue-d2               # the newest shipped version (here blue-d2.v3)
    python scripts/train.py blue-d2.v1            # that version's recipe (about 8 minutes)
    python scripts/train.py blue-d2.fine-tune --dry-run   # a measured alternative, not shipped
    python scripts/train.py pink-d2 --device cuda

It trains (or builds), evaluates on held-out seeds and registers the filter with its manifest entry
in ``filters/``; ``--dry-run`` writes nothing there. Rerunning resumes from ``runs/``.
"""
import argparse
import sys

from e2e_apps.names import id_version, short_id
from recipes import load_recipes, run


def pick(recipes, name):
    """The recipe ``name``, or for a filter id without a version its newest shipped recipe."""
    if name in recipes:
        return name
    versions = sorted((id_version(r["id"]), key) for key, r in recipes.items()
                      if r["shipped"] and short_id(r["id"]) == name)
    if not versions:
        sys.exit(f"train.py: no recipe {name!r}; known: {', '.join(recipes)}")
    return versions[-1][1]


def main(argv=None):
    p = argparse.ArgumentParser(description="Train a shipped point filter from scripts/recipes.toml.")
    p.add_argument("name", help="a recipe (e.g. blue-d2.v1), a filter id (its newest shipped version), or 'list'")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--dry-run", action="store_true", help="train and evaluate, but do not write filters/")
    args = p.parse_args(argv)
    recipes = load_recipes()
    if args.name == "list":
        for key, recipe in recipes.items():
            print(f"{key:20s} {recipe['kind']:6s} -> {recipe['id']}" + ("" if recipe["shipped"] else "  (not shipped)"))
        return
    name = pick(recipes, args.name)
    recipe = recipes[name]
    run(name, recipe, args.device, dry_run=args.dry_run or not recipe["shipped"])


if __name__ == "__main__":
    main()
