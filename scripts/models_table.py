"""Print the models/README.md table of one checkpoint root from its config.json files and the
prediction-error table that `adnode eval model` wrote.

    .venv/bin/python scripts/models_table.py models/diffdrive results/prediction/diffdrive_full
"""

import json
import sys
from pathlib import Path

root, pred = Path(sys.argv[1]), Path(sys.argv[2]) / "prediction_errors.md"
rows = {}
if pred.exists():
    lines = [ln for ln in pred.read_text().splitlines() if ln.startswith("| ")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    for ln in lines[1:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        rows[cells[0]] = dict(zip(head, cells))
order = ["mlp_p1", "mlp_p2", "cadm", "meta", "fixed_node", "adnode_p1", "adnode_p2"]
print("| kind | train / val windows | epochs | train time (s) | val position RMSE @H (m) "
      "| test position RMSE @1 / @10 / @20 (m) |")
print("|---|---|---|---|---|---|")
for kind in order:
    cfg_file = root / kind / "config.json"
    if not cfg_file.exists():
        continue
    t = json.loads(cfg_file.read_text())["training"]
    r = rows.get(kind, {})
    test = " / ".join(r.get(f"position @{s}", "–") for s in (1, 10, 20))
    note = " (adnode_p1's network)" if kind == "fixed_node" else ""
    print(f"| {kind} | {t['train_windows']} / {t['val_windows']} | {t['epochs']}{note} | "
          f"{t['seconds']:.0f} | {t['val_rmse_position_last_step']:.4f} | {test} |")
