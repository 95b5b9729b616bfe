stages:
  validate:
    cmd: python -m stages.validate --out data/params.ok --params params.yaml
    deps:
      - params.yaml
      - stages/validate.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - src/laneintent/config
      - src/laneintent/artifacts.py
      - src/laneintent/errors.py
    outs:
      - data/params.ok:
          persist: true
  download:
    cmd: python -m stages.download --out data/raw --metrics metrics/download.json --details metrics/details/download.json --environment metrics/environment.json --lock requirements.lock --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - src/laneintent/environment.py
      - stages/download.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/config
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/stats.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/data/sources
      - src/laneintent/data/noise.py
      - src/laneintent/processes.py
      - src/laneintent/errors.py
    params:
      - base.seed
      - base.sites
      - download.source
      - download.path
      - download.recording
      - download.highd
      - download.sim.duration_s
      - download.sim.warmup_s
      - download.sim.demand_veh_per_h
      - download.sim.us101_bottleneck_speed_m_s
      - download.sim.i80_bottleneck_speed_m_s
      - download.sim.us101_ramp_share
      - download.sim.us101_exit_share
      - download.sim.i80_ramp_share
      - download.sim.ramp_spread_share
      - download.sim.main_spread_share
      - download.sim.truck_share
      - download.sim.motorcycle_share
      - download.sim.lateral_resolution_m
      - download.sim.lc_sigma
      - download.sim.lc_speed_gain
      - download.sim.lc_speed_gain_right
      - download.sim.lc_keep_right
      - download.sim.lc_strategic
      - download.sim.lc_cooperative
      - download.sim.lc_sublane
      - download.sim.lc_assertive
      - download.sim.lc_impatience
      - download.sim.lc_lane_discipline
      - download.sim.lc_accel_lat_m_s2
      - download.sim.max_speed_lat_m_s
      - download.sim.action_step_s
      - download.sim.upstream_m
      - download.sim.downstream_m
      - download.sim.tracking_noise
      - download.sim.noise_lateral_m
      - download.sim.noise_longitudinal_m
      - download.sim.noise_correlation_s
      - download.sim.noise_jitter_m
      - download.sim.noise_amplitude_spread
      - download.sim.noise_amplitude_max
      - download.sim.noise_moves_lanes
      - download.portal.base_url
      - download.portal.dataset
    outs:
      - data/raw
      - metrics/environment.json:
          cache: false
      - metrics/details/download.json:
          cache: false
    metrics:
      - metrics/download.json:
          cache: false
  preprocess:
    cmd: python -m stages.preprocess --raw data/raw --out data/windows --metrics metrics/preprocess.json --details metrics/details/preprocess.json --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/preprocess.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/config
      - src/laneintent/errors.py
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/split.py
      - src/laneintent/data/windows
      - data/raw
    params:
      - base.seed
      - base.sites
      - preprocess.history_frames
      - preprocess.downsample
      - preprocess.horizon_s
      - preprocess.lk_ttlc_s
      - preprocess.lc_stride_frames
      - preprocess.lk_stride_frames
      - preprocess.lk_keep
      - preprocess.min_dwell_s
      - preprocess.sv_range_m
      - preprocess.synthetic_ahead_m
      - preprocess.synthetic_behind_m
      - preprocess.synthetic_beside_m
      - preprocess.synthetic_lateral_lanes
      - preprocess.smoothing
      - preprocess.test_fraction
    outs:
      - data/windows
      - metrics/details/preprocess.json:
          cache: false
    metrics:
      - metrics/preprocess.json:
          cache: false
  baselines:
    cmd: python -m stages.baselines --windows data/windows --baselines-out metrics/baselines.json --baselines-details metrics/details/baselines.json --imbalance-out metrics/imbalance.json --imbalance-details metrics/details/imbalance.json --timings-out data/timings/baselines.json --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/baselines.py
      - stages/_common.py
      - stages/_models.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/models/checkpoints.py
      - src/laneintent/config
      - src/laneintent/models/encoder.py
      - src/laneintent/models/ensemble.py
      - src/laneintent/models/prior.py
      - src/laneintent/models/linear_scorer.py
      - src/laneintent/errors.py
      - src/laneintent/evaluation/summary.py
      - src/laneintent/evaluation/events.py
      - src/laneintent/experiments/imbalance.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/evaluation/metrics.py
      - src/laneintent/models/autoencoder.py
      - src/laneintent/models/baselines.py
      - src/laneintent/experiments/protocol.py
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/split.py
      - src/laneintent/models/svm.py
      - src/laneintent/models/scaling.py
      - src/laneintent/models/training.py
      - src/laneintent/data/windows
      - data/windows
    params:
      - base.seed
      - base.sites
      - baselines.lc_stride_frames
      - baselines.train_vehicle_share
      - baselines.vcnn
      - baselines.sp_lstm
      - baselines.sp_cnn
      - baselines.training
      - baselines.encoder
      - baselines.encoder_training
      - baselines.svm
      - baselines.imbalance.encoder_windows
      - baselines.imbalance.static_features
      - baselines.imbalance.members
      - baselines.imbalance.smote_neighbours
      - baselines.threads
      - evaluate.critical_ttlc_s
      - evaluate.bootstrap_resamples
      - evaluate.bootstrap_level
    outs:
      - metrics/details/baselines.json:
          cache: false
      - metrics/details/imbalance.json:
          cache: false
    metrics:
      - metrics/baselines.json:
          cache: false
      - metrics/imbalance.json:
          cache: false
  train_ae:
    cmd: python -m stages.train_ae --windows data/windows --out models/ae --live metrics/train_ae --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/train_ae.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - stages/_models.py
      - src/laneintent/models/checkpoints.py
      - src/laneintent/experiments/shared_ae.py
      - src/laneintent/artifacts.py
      - src/laneintent/config
      - src/laneintent/errors.py
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/models/autoencoder.py
      - src/laneintent/models/scaling.py
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/split.py
      - src/laneintent/models/training.py
      - src/laneintent/data/windows
      - data/windows
    params:
      - base.seed
      - base.sites
      - train_ae
    outs:
      - models/ae
      - metrics/train_ae/plots/metrics:
          cache: false
    metrics:
      - metrics/train_ae/metrics.json:
          cache: false
  train_mcbe:
    cmd: python -m stages.train_mcbe --windows data/windows --ae models/ae --out models/mcbe --metrics metrics/train_mcbe.json --details metrics/details/train_mcbe.json --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/train_mcbe.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - stages/_models.py
      - src/laneintent/models/checkpoints.py
      - src/laneintent/models/archive.py
      - src/laneintent/models/svm.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/config
      - src/laneintent/models/encoder.py
      - src/laneintent/models/ensemble.py
      - src/laneintent/models/prior.py
      - src/laneintent/models/linear_scorer.py
      - src/laneintent/errors.py
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/experiments/ae_svm.py
      - src/laneintent/models/autoencoder.py
      - src/laneintent/models/scaling.py
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/split.py
      - src/laneintent/models/training.py
      - src/laneintent/data/windows
      - data/windows
      - models/ae
    params:
      - base.seed
      - base.sites
      - preprocess.history_frames
      - preprocess.downsample
      - preprocess.horizon_s
      - preprocess.lk_ttlc_s
      - preprocess.lc_stride_frames
      - preprocess.lk_stride_frames
      - preprocess.lk_keep
      - preprocess.min_dwell_s
      - preprocess.sv_range_m
      - preprocess.synthetic_ahead_m
      - preprocess.synthetic_behind_m
      - preprocess.synthetic_beside_m
      - preprocess.synthetic_lateral_lanes
      - preprocess.smoothing
      - preprocess.test_fraction
      - train_ae
      - mcbe.n_estimators
      - mcbe.encoder_placement
      - mcbe.static_features
      - mcbe.svm
      - mcbe.per_learner
    outs:
      - models/mcbe
      - metrics/details/train_mcbe.json:
          cache: false
    metrics:
      - metrics/train_mcbe.json:
          cache: false
  evaluate:
    cmd: python -m stages.evaluate --windows data/windows --ae models/ae --mcbe models/mcbe --metrics metrics/evaluate.json --details metrics/details/evaluate.json --plots metrics/plots --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/evaluate.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - stages/_models.py
      - src/laneintent/models/checkpoints.py
      - src/laneintent/models/archive.py
      - src/laneintent/models/svm.py
      - src/laneintent/evaluation/summary.py
      - src/laneintent/evaluation/events.py
      - src/laneintent/evaluation/metrics.py
      - src/laneintent/evaluation/plots.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/config
      - src/laneintent/models/encoder.py
      - src/laneintent/models/ensemble.py
      - src/laneintent/models/prior.py
      - src/laneintent/models/linear_scorer.py
      - src/laneintent/errors.py
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/experiments/ae_svm.py
      - src/laneintent/models/autoencoder.py
      - src/laneintent/models/scaling.py
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/split.py
      - src/laneintent/models/training.py
      - src/laneintent/data/windows
      - data/windows
      - models/ae
      - models/mcbe
    params:
      - base.seed
      - base.sites
      - train_ae
      - mcbe.encoder_placement
      - mcbe.static_features
      - evaluate
    outs:
      - metrics/details/evaluate.json:
          cache: false
      - metrics/plots/metrics_vs_members.png:
          cache: false
      - metrics/plots/lc_probability_vs_ttlc.png:
          cache: false
      - metrics/plots/confusion.png:
          cache: false
      - metrics/plots/reliability.png:
          cache: false
      - metrics/plots/by_members.csv:
          cache: false
      - metrics/plots/detection.csv:
          cache: false
      - metrics/plots/reliability.csv:
          cache: false
      - metrics/plots/confusion.csv:
          cache: false
    metrics:
      - metrics/evaluate.json:
          cache: false
  generalize:
    cmd: python -m stages.generalize --windows data/windows --metrics metrics/generalize.json --details metrics/details/generalize.json --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/generalize.py
      - stages/_common.py
      - stages/_models.py
      - src/laneintent/models/checkpoints.py
      - src/laneintent/models/svm.py
      - src/laneintent/evaluation/summary.py
      - src/laneintent/evaluation/events.py
      - src/laneintent/evaluation/metrics.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/config
      - src/laneintent/models/encoder.py
      - src/laneintent/models/ensemble.py
      - src/laneintent/models/prior.py
      - src/laneintent/models/linear_scorer.py
      - src/laneintent/errors.py
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/experiments/ae_svm.py
      - src/laneintent/experiments/generalization.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - src/laneintent/experiments/shared_ae.py
      - src/laneintent/models/autoencoder.py
      - src/laneintent/models/scaling.py
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/split.py
      - src/laneintent/models/training.py
      - src/laneintent/data/windows
      - data/windows
    params:
      - base.seed
      - base.sites
      - train_ae
      - mcbe.encoder_placement
      - mcbe.svm
      - mcbe.per_learner
      - evaluate
      - generalize.n_estimators
      - generalize.target_split
      - generalize.pair
      - generalize.threads
    metrics:
      - metrics/generalize.json:
          cache: false
    outs:
      - metrics/details/generalize.json:
          cache: false
  transfer:
    cmd: python -m stages.transfer --windows data/windows --raw data/raw --download metrics/details/download.json --ae models/ae --mcbe models/mcbe --evaluate metrics/details/evaluate.json --metrics metrics/transfer.json --details metrics/details/transfer.json --fidelity metrics/fidelity.json --fidelity-details metrics/details/fidelity.json --plots metrics/plots --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/transfer.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/models/checkpoints.py
      - src/laneintent/models/archive.py
      - src/laneintent/config
      - src/laneintent/models/encoder.py
      - src/laneintent/models/ensemble.py
      - src/laneintent/models/prior.py
      - src/laneintent/models/linear_scorer.py
      - src/laneintent/errors.py
      - src/laneintent/evaluation/summary.py
      - src/laneintent/evaluation/events.py
      - src/laneintent/evaluation/paper.py
      - src/laneintent/evaluation/fidelity
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/evaluation/metrics.py
      - src/laneintent/experiments/ae_svm.py
      - src/laneintent/models/autoencoder.py
      - src/laneintent/models/scaling.py
      - src/laneintent/data/noise.py
      - src/laneintent/evaluation/plots.py
      - src/laneintent/data/reference
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/sources
      - src/laneintent/data/split.py
      - src/laneintent/data/stats.py
      - src/laneintent/models/svm.py
      - src/laneintent/models/training.py
      - src/laneintent/experiments/transfer.py
      - src/laneintent/experiments/real_road.py
      - src/laneintent/data/windows
      - metrics/details/download.json
      - data/raw
      - data/windows
      - models/ae
      - models/mcbe
      - metrics/details/evaluate.json
    params:
      - base.seed
      - base.sites
      - preprocess.history_frames
      - preprocess.downsample
      - preprocess.horizon_s
      - preprocess.lk_ttlc_s
      - preprocess.lc_stride_frames
      - preprocess.lk_stride_frames
      - preprocess.lk_keep
      - preprocess.min_dwell_s
      - preprocess.sv_range_m
      - preprocess.synthetic_ahead_m
      - preprocess.synthetic_behind_m
      - preprocess.synthetic_beside_m
      - preprocess.synthetic_lateral_lanes
      - preprocess.smoothing
      - preprocess.test_fraction
      - train_ae
      - mcbe.encoder_placement
      - mcbe.static_features
      - evaluate
      - transfer
    outs:
      - metrics/details/transfer.json:
          cache: false
      - metrics/details/fidelity.json:
          cache: false
      - metrics/plots/transfer_lc_probability_vs_ttlc.png:
          cache: false
      - metrics/plots/fidelity.png:
          cache: false
      - metrics/plots/fidelity_profile.png:
          cache: false
      - metrics/plots/transfer_detection.csv:
          cache: false
    metrics:
      - metrics/transfer.json:
          cache: false
      - metrics/fidelity.json:
          cache: false
  operating:
    cmd: python -m stages.operating --models models --raw data/raw --windows data/windows --metrics metrics/operating.json --details metrics/details/operating.json --plots metrics/plots --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/operating.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/config
      - src/laneintent/errors.py
      - src/laneintent/predictor.py
      - src/laneintent/experiments/operating_point.py
      - src/laneintent/experiments/transfer.py
      - src/laneintent/experiments/ae_svm.py
      - src/laneintent/evaluation/operating.py
      - src/laneintent/evaluation/events.py
      - src/laneintent/evaluation/metrics.py
      - src/laneintent/evaluation/summary.py
      - src/laneintent/evaluation/fidelity/intervals.py
      - src/laneintent/evaluation/fidelity/lane_changes.py
      - src/laneintent/evaluation/fidelity/lateral.py
      - src/laneintent/evaluation/fidelity/windows.py
      - src/laneintent/live/events.py
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/data/noise.py
      - src/laneintent/data/reference/__init__.py
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/sources/__init__.py
      - src/laneintent/data/split.py
      - src/laneintent/data/windows
      - src/laneintent/models/archive.py
      - src/laneintent/models/autoencoder.py
      - src/laneintent/models/encoder.py
      - src/laneintent/models/ensemble.py
      - src/laneintent/models/linear_scorer.py
      - src/laneintent/models/prior.py
      - src/laneintent/models/scaling.py
      - src/laneintent/models/svm.py
      - src/laneintent/models/training.py
      - models/ae
      - models/mcbe
      - data/raw
      - data/windows
    params:
      - base.seed
      - base.sites
      - transfer.sample
      - live.threshold
      - live.consecutive_steps
      - operating
    outs:
      - metrics/details/operating.json:
          cache: false
      - metrics/plots/operating_curve_simulated.csv:
          cache: false
      - metrics/plots/operating_curve_real.csv:
          cache: false
      - metrics/plots/operating_reliability.csv:
          cache: false
    metrics:
      - metrics/operating.json:
          cache: false
  live:
    cmd: python -m stages.live --models models --operating metrics/details/operating.json --metrics metrics/live.json --details metrics/details/live.json --plots metrics/plots --timings data/timings/live.json --params params.yaml
    deps:
      - data/params.ok
      - requirements.lock
      - stages/live.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/artifacts.py
      - src/laneintent/headline.py
      - src/laneintent/config
      - src/laneintent/errors.py
      - src/laneintent/predictor.py
      - src/laneintent/live/announcer.py
      - src/laneintent/live/buffer.py
      - src/laneintent/live/events.py
      - src/laneintent/live/loop.py
      - src/laneintent/live/plots.py
      - src/laneintent/live/scene.py
      - src/laneintent/live/slots.py
      - src/laneintent/live/tracking.py
      - src/laneintent/data/labels.py
      - src/laneintent/data/lanechanges.py
      - src/laneintent/data/noise.py
      - src/laneintent/data/schema.py
      - src/laneintent/data/sites.py
      - src/laneintent/data/split.py
      - src/laneintent/data/sources/__init__.py
      - src/laneintent/data/sources/ngsim/__init__.py
      - src/laneintent/data/sources/ngsim/units.py
      - src/laneintent/data/sources/sim.py
      - src/laneintent/data/sources/sim_fcd.py
      - src/laneintent/data/sources/sumo_network.py
      - src/laneintent/processes.py
      - src/laneintent/data/windows
      - src/laneintent/evaluation/events.py
      - src/laneintent/evaluation/metrics.py
      - src/laneintent/evaluation/operating.py
      - src/laneintent/experiments/ae_svm.py
      - src/laneintent/models/archive.py
      - src/laneintent/models/autoencoder.py
      - src/laneintent/models/encoder.py
      - src/laneintent/models/ensemble.py
      - src/laneintent/models/prior.py
      - src/laneintent/models/linear_scorer.py
      - src/laneintent/models/scaling.py
      - src/laneintent/models/svm.py
      - src/laneintent/models/training.py
      - models/ae
      - models/mcbe
      - metrics/details/operating.json
    params:
      - base.seed
      - download.sim.duration_s
      - download.sim.warmup_s
      - download.sim.demand_veh_per_h
      - download.sim.us101_bottleneck_speed_m_s
      - download.sim.i80_bottleneck_speed_m_s
      - download.sim.us101_ramp_share
      - download.sim.us101_exit_share
      - download.sim.i80_ramp_share
      - download.sim.ramp_spread_share
      - download.sim.main_spread_share
      - download.sim.truck_share
      - download.sim.motorcycle_share
      - download.sim.lateral_resolution_m
      - download.sim.lc_sigma
      - download.sim.lc_speed_gain
      - download.sim.lc_speed_gain_right
      - download.sim.lc_keep_right
      - download.sim.lc_strategic
      - download.sim.lc_cooperative
      - download.sim.lc_sublane
      - download.sim.lc_assertive
      - download.sim.lc_impatience
      - download.sim.lc_lane_discipline
      - download.sim.lc_accel_lat_m_s2
      - download.sim.max_speed_lat_m_s
      - download.sim.action_step_s
      - download.sim.upstream_m
      - download.sim.downstream_m
      - download.sim.tracking_noise
      - download.sim.noise_lateral_m
      - download.sim.noise_longitudinal_m
      - download.sim.noise_correlation_s
      - download.sim.noise_jitter_m
      - download.sim.noise_amplitude_spread
      - download.sim.noise_amplitude_max
      - download.sim.noise_moves_lanes
      - live
      - operating.thresholds
      - operating.consecutive_steps
    outs:
      - metrics/details/live.json:
          cache: false
      - metrics/plots/live_operating_curve.csv:
          cache: false
      - metrics/plots/live_lead_time.png:
          cache: false
      - metrics/plots/live_lead_time.csv:
          cache: false
    metrics:
      - metrics/live.json:
          cache: false
  report:
    cmd: python -m stages.report --download metrics/details/download.json --environment metrics/environment.json --preprocess metrics/details/preprocess.json --evaluate metrics/details/evaluate.json --generalize metrics/details/generalize.json --baselines metrics/details/baselines.json --imbalance metrics/details/imbalance.json --transfer metrics/details/transfer.json --fidelity metrics/details/fidelity.json --figure plots/metrics_vs_members.png --figure plots/lc_probability_vs_ttlc.png --figure plots/confusion.png --figure plots/reliability.png --figure plots/transfer_lc_probability_vs_ttlc.png --figure plots/fidelity.png --figure plots/fidelity_profile.png --out metrics/report.md
    deps:
      - data/params.ok
      - stages/report.py
      - stages/_common.py
      - src/laneintent/experiments/parallel.py
      - src/laneintent/processes.py
      - src/laneintent/artifacts.py
      - src/laneintent/config
      - src/laneintent/errors.py
      - src/laneintent/data/labels.py
      - src/laneintent/evaluation/paper.py
      - src/laneintent/evaluation/report.py
      - metrics/details/download.json
      - metrics/environment.json
      - metrics/details/preprocess.json
      - metrics/details/evaluate.json
      - metrics/details/generalize.json
      - metrics/details/baselines.json
      - metrics/details/imbalance.json
      - metrics/details/transfer.json
      - metrics/details/fidelity.json
    outs:
      - metrics/report.md:
          cache: false

# One spec per figure (docs/dvc-views.md); the templates are in .dvc/plots/. TTLC runs from
# the horizon down to the crossing, as in the paper; classes in LCL / LK / LCR order.
plots:
  - Autoencoder training loss:
      template: .dvc/plots/series.json
      x: step
      y:
        metrics/train_ae/plots/metrics/train_loss.tsv: train_loss
        metrics/train_ae/plots/metrics/val_loss.tsv: val_loss
      x_label: epoch
      y_label: reconstruction loss (MSE, scaled features)
  - Multiclass performance vs number of base learners:
      template: .dvc/plots/series.json
      x: n_members
      y:
        metrics/plots/by_members.csv: [LCL_recall, LK_recall, LCR_recall, LCL_precision,
          LK_precision, LCR_precision, accuracy]
      x_label: number of base learners
      y_label: recall / precision / accuracy (balanced test set)
  - Mean predicted lane-change probability vs TTLC:
      template: .dvc/plots/ttlc_reversed.json
      x: ttlc_s
      y:
        metrics/plots/detection.csv: [member_mean, ensemble_mean]
      x_label: TTLC (s)
      y_label: mean P(true lane-change class)
  - Lane-change probability vs TTLC, simulated test set vs real US-101:
      template: .dvc/plots/ttlc_reversed.json
      x: ttlc_s
      y:
        metrics/plots/transfer_detection.csv: [simulated_mean, real_mean, real_noisy_mean]
      x_label: TTLC (s)
      y_label: mean P(true lane-change class), ensemble
  - Confusion matrix (balanced test set):
      template: .dvc/plots/confusion_ordered.json
      x: predicted
      y:
        metrics/plots/confusion.csv: actual
      x_label: predicted class
      y_label: actual class
  - Reliability (balanced test set):
      template: .dvc/plots/reliability.json
      x: confidence
      y:
        metrics/plots/reliability.csv: accuracy
      x_label: confidence (largest class probability)
      y_label: accuracy
  - Live loop, lead time of announced lane changes:
      template: bar_horizontal
      x: crossings
      y:
        metrics/plots/live_lead_time.csv: lead_s
      x_label: lane changes
      y_label: lead time (s)
  - Operating curve, simulated test stream (tuning and report halves):
      template: .dvc/plots/operating_curve.json
      x: false_alarms_per_vehicle_hour
      y:
        metrics/plots/operating_curve_simulated.csv: announced_lead_ge_1s
      x_label: false alarms per vehicle-hour (symmetric log scale)
      y_label: share of lane changes announced >= 1 s ahead
  - Operating curve, real US-101 sample:
      template: .dvc/plots/operating_curve.json
      x: false_alarms_per_vehicle_hour
      y:
        metrics/plots/operating_curve_real.csv: announced_lead_ge_1s
      x_label: false alarms per vehicle-hour (symmetric log scale)
      y_label: share of lane changes announced >= 1 s ahead
  - Operating curve, live loop:
      template: .dvc/plots/operating_curve.json
      x: false_alarms_per_vehicle_hour
      y:
        metrics/plots/live_operating_curve.csv: announced_lead_ge_1s
      x_label: false alarms per vehicle-hour (symmetric log scale)
      y_label: share of lane changes announced >= 1 s ahead
  - Reliability on the simulated stream, by prior:
      template: .dvc/plots/reliability_by_prior.json
      x: confidence
      y:
        metrics/plots/operating_reliability.csv: accuracy
      x_label: confidence (largest class probability)
      y_label: accuracy (report half of the stream)
  - metrics/plots/metrics_vs_members.png
  - metrics/plots/lc_probability_vs_ttlc.png
  - metrics/plots/confusion.png
  - metrics/plots/reliability.png
  - metrics/plots/transfer_lc_probability_vs_ttlc.png
  - metrics/plots/fidelity.png
  - metrics/plots/fidelity_profile.png
  - metrics/plots/live_lead_time.png
