# recipes/report.py. Schema and defaults: boots_trl.report.ReportConfig.
defaults:
  - report_schema
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: report
    header: |
      report: regenerate docs/results.md (and its data figures) from docs/results/*.json.
      python recipes/report.py              # write the page and figures
      python recipes/report.py check=true   # exit 2 naming the first line that differs
