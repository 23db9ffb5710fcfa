# gr_monitor_node in the demo (make demo, tools/scenario.py stiffness_drift): sim time; everything
# else at the defaults a plain `ros2 run gr_monitor gr_monitor_node` gets (10 s windows, a regular
# mu check every 10 s plus the event-triggered ones, the forecast).
/**:
  ros__parameters:
    use_sim_time: true
    preset: sanches2013
