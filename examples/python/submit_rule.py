#!/usr/bin/env python3
"""Submits a rule to a rule base and prints the verifier's report: the verdict, each check with
how it was answered, and the reasons (the report of `rbs rule check --json`).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/submit_rule.py [--db rules.db] [--add]
"""
import argparse
import json

import rbs

RULE = '''rule close_ahead.faster "Do not accelerate with a vehicle close ahead in the lane":
  forbid faster
  when exists v in vehicles:
    v.x > 0 and v.x < 15 and abs(v.y) < 2
  class rear_end
'''


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--db", default="rules.db", help="the rule database (created if missing)")
    p.add_argument("--add", action="store_true", help="commit the rule when it is accepted")
    p.add_argument("--json", action="store_true", help="print the whole report as JSON")
    args = p.parse_args()
    base = rbs.RuleBase(args.db)
    try:
        report = base.add(RULE) if args.add else base.check(RULE)
    except rbs.RuleError as e:  # e.g. a typo in the rule: FILE:LINE:COL: error: ...
        raise SystemExit(f"error: {e}")
    if args.json:
        print(json.dumps(report, indent=2))
        return
    for rule in report["rules"]:
        print(f"{rule['name']} (forbid {' '.join(rule['actions'])}): {rule['verdict']}")
        for kind, check in rule["checks"].items():
            by = f" (by {check['by']})" if "by" in check else ""
            print(f"  {kind:16} {check['result']}{by}")
        for reason in rule["reasons"]:
            print(f"  reason: {reason}")
    print(f"{len(base.rules())} active rules in {base.path}")


if __name__ == "__main__":
    main()
