# One section per stage plus the shared `base`. Every key is validated when a stage starts.
base:
  seed: 0                 # fans out to every random choice of every stage
  sites: [us101, i80]

download:
  source: sim             # sim (SUMO, offline) | ngsim (US DOT portal) | local (files you have)
  path: ""                # local: directory/file with trajectories-*.txt, portal CSV or site zips
  sim:
    duration_s: 120.0     # recorded seconds per recording (NGSIM: 900)
    warmup_s: 60.0        # simulated before recording starts, so the road is filled
    demand_veh_per_h: [5000.0, 6500.0, 8000.0]   # mainline inflow: mild, moderate, heavy
    ramp_share: 0.08
    truck_share: 0.03
    motorcycle_share: 0.01
    lateral_resolution_m: 0.4
    lc_sigma: 0.25
    lc_speed_gain: 0.15
    lc_keep_right: 0.1
    max_speed_lat_m_s: 1.0
    tracking_noise: true
    noise_lateral_m: 0.15
    noise_longitudinal_m: 0.3
  portal:
    base_url: https://data.transportation.gov
    dataset: 8ect-6jqj
    page_size: 50000
    max_retries: 6
    backoff_s: 2.0
    timeout_s: 120.0
    cache_dir: data/portal_cache
