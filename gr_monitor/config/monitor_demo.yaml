# gr_monitor_node in the demo (make demo, tools/scenario.py stiffness_drift): sim time, a 5 s
# identification window (it lags a drift by about 2.5 s) and a mu check every 4 s of data.
/**:
  ros__parameters:
    use_sim_time: true
    preset: sanches2013
    id_window_s: 5.0
    margin_period_s: 4.0
