#!/usr/bin/env python3
"""Markdown table of the payload-mismatch study from a sweep's table.csv.

scara-mj sweep payload_mismatch --out renders/payload_mismatch
python scripts/payload_study_table.py renders/payload_mismatch/table.csv
"""

import csv
import sys

rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["status"] == "ok"]
show = ("0.0", "0.15", "0.3")
print("| controller | integral | payload [kg] | max hinge error [rad] | max quill error [m] | final error [rad or m] |")
print("|---|---|---|---|---|---|")
for r in sorted(rows, key=lambda r: (r["controller"], r["integral"], float(r["payload_mass"]))):
    if r["payload_mass"] in show:
        hinge = max(float(r["max_err_theta1"]), float(r["max_err_theta2"]))
        print(
            f"| {r['controller']} | {r['integral']} | {float(r['payload_mass']):.2f} | {hinge:.2e} | "
            f"{float(r['max_err_d3']):.2e} | {float(r['final_err_max']):.2e} |"
        )
