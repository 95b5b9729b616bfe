# One section per stage plus the shared base; why each value: docs/params-evidence.md
base:
  sites:                      # any of us101, i80, highd
  - us101
  - i80
  seed: 0                     # fans out to every random choice of every stage

download:
  source: sim                 # sim (SUMO) | ngsim (US DOT portal) | local (your files) | highd
  path: ''                    # local / highd: directory or file of the trajectories
  sumo_mismatch: warn         # installed SUMO other than requirements.lock's: warn | error
  recording: ''               # local: NGSIM period of files whose times lost precision
  sim:                        # SUMO sublane model, calibrated to NGSIM and the real US-101 sample
    duration_s: 900.0         # recorded seconds per recording (NGSIM: 15 minutes)
    warmup_s: 60.0            # simulated before recording starts, so the road is filled
    demand_veh_per_h:         # mainline inflow per recording: mild, moderate, heavy
    - 6000.0
    - 7000.0
    - 8000.0
    us101_bottleneck_speed_m_s:  # speed held just downstream, per recording (m/s)
    - 8.0
    - 6.0
    - 7.0
    i80_bottleneck_speed_m_s:    # the same on I-80 (m/s)
    - 8.0
    - 6.0
    - 7.0
    us101_ramp_share: 0.01    # on-ramp inflow / mainline inflow
    us101_exit_share: 0.01    # share of traffic leaving by the US-101 off-ramp
    i80_ramp_share: 0.08      # on-ramp inflow / mainline inflow
    ramp_spread_share: 0.3    # ramp traffic bound for a random lane downstream
    main_spread_share: 0.04   # through traffic bound for a random lane downstream
    truck_share: 0.03         # NGSIM class 3
    motorcycle_share: 0.01    # NGSIM class 1
    lateral_resolution_m: 0.4 # sublane width (m, --lateral-resolution)
    lc_sigma: 0.8             # lateral wander of lane keepers (lcSigma, 0-1)
    lc_speed_gain: 0.01       # SL2015 eagerness to change for speed (lcSpeedGain)
    lc_speed_gain_right: 1.0  # passing on the right as readily as on the left (lcSpeedGainRight)
    lc_keep_right: 0.5        # lcKeepRight
    lc_strategic: 4.0         # lcStrategic
    lc_cooperative: 1.0       # lcCooperative (0-1)
    lc_sublane: 1.0           # lcSublane
    lc_assertive: 2.0         # lcAssertive (> 0)
    lc_impatience: 0.5        # lcImpatience (-1 to 1)
    lc_lane_discipline: 0.0   # lcLaneDiscipline
    lc_accel_lat_m_s2: 0.35   # lateral acceleration bound (m/s2, lcAccelLat)
    max_speed_lat_m_s: 0.9    # lateral speed bound (m/s, maxSpeedLat)
    action_step_s: 0.1        # drivers' decision interval (s, multiple of 0.1)
    upstream_m: 300.0         # road before the recorded section (m)
    downstream_m: 120.0       # road after it (m)
    parallel_runs: 3          # SUMO processes at once (capped at the CPU count)
    tracking_noise: true      # add video-tracking error to the positions
    noise_lateral_m: 0.22     # std of the smooth lateral position error (m)
    noise_longitudinal_m: 0.3 # std of the smooth longitudinal position error (m)
    noise_correlation_s: 1.5  # correlation time of that error (s)
    noise_jitter_m: 0.0       # white frame-to-frame jitter on top (m; raw NGSIM-like ~0.1)
    noise_amplitude_spread: 0.8  # log-normal spread of the per-vehicle noise amplitude
    noise_amplitude_max: 4.0  # bound on that per-vehicle factor
    noise_moves_lanes: false  # true: lane ids off the noisy position (fake changes)
  portal:                     # download.source ngsim: the US DOT open-data portal
    base_url: https://data.transportation.gov
    dataset: 8ect-6jqj        # NGSIM trajectory dataset id
    page_size: 50000          # rows per request
    max_retries: 6
    backoff_s: 2.0            # first retry wait (s), doubled per retry
    timeout_s: 120.0          # per request (s)
    cache_dir: data/portal_cache
    require_count: false      # true: fail without a usable row count
  highd:                      # site highd (base.sites), read from highD's CSV files
    recordings: all           # all | a list of recording ids (the XX of XX_tracks.csv)
    path: ''                  # directory of XX_tracks.csv; '' = download.path

preprocess:
  history_frames: 40          # 4 s of history at 10 Hz (paper)
  downsample: 2               # keep every 2nd frame, last one included: 20 time steps
  horizon_s: 4.0              # LC when the lane differs this long after the last frame (s)
  lk_ttlc_s: 6.0              # TTLC stored for lane-keeping windows (s)
  lc_stride_frames: 1         # one LC window per frame before each change
  lk_stride_frames: 2         # LK windows every 0.2 s of lane keeping
  lk_keep: 0.5                # random share of LK windows kept (the paper halves its LKs)
  min_dwell_s: 0.5            # lane-id runs shorter than this are tracking flicker (s)
  sv_range_m: 100.0           # surrounding vehicles further away become synthetic (m)
  synthetic_ahead_m: 100.0    # synthetic preceding vehicles: this far ahead (m)
  synthetic_behind_m: -35.0   # synthetic following vehicles: this far behind (m)
  synthetic_beside_m: 0.0     # synthetic immediate neighbours: this far along the road (m)
  synthetic_lateral_lanes: 1.0  # synthetic neighbours: this many lane widths to the side
  smoothing:                  # of the lateral track before features
    method: none              # none (paper) | savgol (Savitzky-Golay)
    window: 11                # savgol: frames (odd)
    order: 2                  # savgol: polynomial order
  test_fraction: 0.25         # vehicle-disjoint test split, per recording
  workers: 2                  # threads building windows
  row_group_windows: 32768    # windows per Parquet row group (and per unit of work)
  compression: zstd           # none | snappy | lz4 | zstd
  feature_layout: binary      # binary (one (20, 36) float32 column) | columns (720 columns)

train_ae:
  model:                      # LSTM autoencoder (paper: embedding 512)
    n_features: 36
    seq_len: 20
    embedding: 64
    layers: 1
    linear_bottleneck: true   # the authors' extra linear E -> E after the encoder LSTM
    decoder_width: 2          # decoder LSTM hidden size = this x embedding
    dropout: 0.0
  training:                   # paper: lr 1e-4, up to 100 epochs, patience 25
    epochs: 10
    batch_size: 256
    learning_rate: 0.003
    weight_decay: 0.01
    grad_clip_norm: 0.25
    patience: 4               # epochs without validation gain before stopping
    validation_fraction: 0.1  # of the training vehicles, for early stopping
    device: auto              # auto (CUDA when available) | cpu | cuda
  max_windows: 12000          # random training subset (0 = all windows, as the paper)

mcbe:
  n_estimators: 5             # base learners (paper: up to 20)
  encoder_placement: shared   # shared (one AE from train_ae) | per_learner (one AE per member)
  static_features: true       # AE-SVM* (encoding + 7 one-hot static features) | AE-SVM
  n_jobs: 1                   # processes fitting the members
  svm:
    kind: linear_primal       # linear_primal (fast) | svc_linear (the authors' libsvm SVC)
    C: 1.0
    calibration_cv: 5         # folds of the probability calibration
  per_learner:                # encoder_placement per_learner only
    warm_start: true          # fine-tune the train_ae autoencoder (false: from scratch)
    epochs: 1                 # fine-tuning epochs per member
    max_windows: 3000         # bag windows each member's autoencoder trains on (0 = all)

evaluate:
  critical_ttlc_s: 1.5        # an LC predicted as LK is a critical FN up to this TTLC (s)
  ttlc_bin_s: 0.1             # TTLC bin width of the curves (s)
  horizon_s: 4.0              # = preprocess.horizon_s
  event_thresholds_s:         # share of events flagged on the correct side at TTLC >= each (s)
  - 1.0
  - 2.0
  - 3.0
  calibration_bins: 10
  bootstrap_resamples: 1000
  bootstrap_level: 0.95

baselines:                    # the paper's undersampling protocol and imbalance comparators
  lc_stride_frames: 5         # sparse LCs: LC windows at TTLC 0.1, 0.6, 1.1, ... s
  train_vehicle_share: 0.67   # share of training vehicles both parts learn from (paper: 1)
  vcnn:                       # V-CNN: one Conv1d over the TV's 4 features
    seq_len: 20
    channels: 4
    kernel_size: 5
    head:                     # MLP 128-64-32-3
      hidden:
      - 128
      - 64
      - 32
      batch_norm:
      - true
      - true
      - false
      dropout:
      - 0.5
      - 0.15
      - 0.0
      activation: rrelu       # rrelu | prelu | relu
  sp_lstm:                    # SP-LSTM: LSTM encoders + Social-LSTM pooling of the 8 SVs
    seq_len: 20
    tv_hidden: 32
    sv_hidden: 8
    social: 32
    head:
      hidden:
      - 128
      - 64
      - 32
      batch_norm:
      - true
      - true
      - false
      dropout:
      - 0.5
      - 0.15
      - 0.0
      activation: rrelu       # rrelu | prelu | relu
  sp_cnn:                     # SP-CNN: the same with Conv1d encoders
    seq_len: 20
    channels: 16
    kernel_size: 5
    tv_hidden: 32
    sv_hidden: 16
    social: 32
    head:
      hidden:
      - 128
      - 64
      - 32
      batch_norm:
      - true
      - true
      - false
      dropout:
      - 0.5
      - 0.15
      - 0.0
      activation: rrelu       # rrelu | prelu | relu
  training:                   # the networks (paper: lr 1e-4)
    epochs: 40
    batch_size: 256
    learning_rate: 0.0001
    weight_decay: 0.01
    grad_clip_norm: 0.25
    patience: 10
    validation_fraction: 0.1  # of the training vehicles, for early stopping
    device: auto              # auto | cpu | cuda
  encoder:                    # autoencoder of AE-SVM / AE-SVM* and the comparators
    n_features: 36
    seq_len: 20
    embedding: 32
    layers: 1
    linear_bottleneck: true
    decoder_width: 2
    dropout: 0.0
  encoder_training:
    epochs: 12
    batch_size: 256
    learning_rate: 0.003
    weight_decay: 0.01
    grad_clip_norm: 0.25
    patience: 4
    validation_fraction: 0.1
    device: auto
  svm:
    kind: linear_primal       # linear_primal (fast) | svc_linear (the authors' libsvm SVC)
    C: 1.0
    calibration_cv: 5
  imbalance:
    encoder_windows: 4000     # training windows of the comparators' autoencoder (0 = all)
    static_features: true     # comparators see encoding + 7 static one-hot features
    members:                  # ensemble sizes of EasyEnsemble, BalancedBagging and MCBE
    - 5
    - 20
    smote_neighbours: 5
    n_jobs: 1
  threads: 1                  # CPU threads of torch and BLAS (0 = library defaults)
  workers: 2                  # processes side by side (2x memory); 1 = one after the other

generalize:
  n_estimators: 5             # ensemble size of AE-SVM5 / AE-SVM5* (paper: 5)
  target_split: all           # all (every window of the other site) | test (its test vehicles)
  pair:                       # train on one, score on the other, both ways
  - us101
  - i80
  threads: 1                  # CPU threads of torch and BLAS per direction (0 = defaults)
  workers: 2                  # both directions side by side; 1 = one after the other

transfer:                     # the trained ensemble on the real US-101 sample (test only)
  sample: ''                  # NGSIM text file (.txt/.gz) instead of the shipped sample
  added_noise:                # raw NGSIM's tracking noise on the sample (studies/raw_noise_fit.py)
    lateral_m: 0.01           # std of the smooth lateral error (m)
    longitudinal_m: 0.3       # std of the smooth longitudinal error (m)
    correlation_s: 1.0        # its correlation time (s)
    jitter_m: 0.0             # white frame-to-frame jitter (m)
  heavy_noise:                # stress test: several times raw NGSIM's noise
    lateral_m: 0.15
    longitudinal_m: 0.3
    correlation_s: 1.0
    jitter_m: 0.05
  input_smoothing:            # both noisy samples once more with their input smoothed
    method: savgol            # none | savgol
    window: 11                # frames (odd)
    order: 2                  # polynomial order

live:                         # the predictor inside a running SUMO scene (laneintent live)
  site: us101
  recording: heavy            # mild | moderate | heavy (download.sim lists)
  duration_s: 120.0           # simulated seconds
  threshold: 0.5              # announce a side when its probability is >= this ...
  consecutive_steps: 3        # ... on this many consecutive 0.1 s steps
  horizon_s: 4.0              # an announcement matches a crossing at most this much later (s)
  lead_thresholds_s:          # shares of lane changes announced at least this early (s)
  - 1.0
  - 2.0
  histogram_bin_s: 0.25       # lead-time histogram bins (s)
  bootstrap_resamples: 1000   # vehicle bootstrap of the lead-time intervals
  bootstrap_level: 0.95
  threads: 1                  # torch/BLAS threads of the loop (latency on one core)
  decision: chosen            # chosen (operating's point) | fixed (threshold, steps above)

operating:                    # the default operating point of the stream decision
  vehicle_share: 0.2          # seeded share of simulated test vehicles, every window scored
  thresholds:                 # announcer thresholds swept (balanced probabilities)
  - 0.5
  - 0.7
  - 0.8
  - 0.85
  - 0.88
  - 0.9
  - 0.91
  - 0.92
  - 0.925
  - 0.93
  - 0.935
  - 0.94
  - 0.945
  consecutive_steps:          # numbers of consecutive 0.1 s steps swept
  - 1
  - 3
  - 5
  - 10
  - 20
  lead_s: 1.0                 # target: most lane changes announced at least this early (s) ...
  max_false_alarms_per_vehicle_hour: 10.0  # ... with at most this many false alarms
  bootstrap_resamples: 1000   # vehicle bootstrap of the report half's intervals
  bootstrap_level: 0.95
  calibration_bins: 10        # equal-width confidence bins of the reliability diagrams
