stages:
  download:
    cmd: python -m stages.download --out data/raw --metrics metrics/download.json --params params.yaml
    deps:
      - stages/download.py
      - stages/_common.py
      - src/laneintent/config.py
      - src/laneintent/schema.py
      - src/laneintent/sites.py
      - src/laneintent/stats.py
      - src/laneintent/lanechanges.py
      - src/laneintent/artifacts.py
      - src/laneintent/sources
    params:
      - base.seed
      - base.sites
      - download
    outs:
      - data/raw
    metrics:
      - metrics/download.json:
          cache: false
