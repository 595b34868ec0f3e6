<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS settings of every rths_nodes process (the nodes, the composed graph, replay and
  scripts/dds_hop.py).  rths_nodes.nodes.dds_profile points FASTRTPS_DEFAULT_PROFILES_FILE at
  this file before rclpy starts, unless the environment already names a profiles file (then
  that file is used instead, and these settings are the user's to copy).

  nackSupressionDuration (default 0 s): after a reliable writer sends a sample to a reader in
  another process, the reader's proxy in the writer restarts a timer that, once it fires,
  lets a NACK for that sample be answered.  At 0 s every sample arms the timer anew, and
  arming it wakes the process's Fast DDS event thread: one wake-up per sample and reader, ~16
  per control step of the six-process graph.  At 20 ms one wake-up covers every sample sent
  in the next 20 ms.  Nothing is lost by it: a reader NACKs a missing sample only in answer
  to a heartbeat (every 3 s, or when the writer's history is full), and a NACK arriving
  later than 20 ms after the send is answered as before.  Measured on the 2-core host
  (scripts/rths_launch.sh, six processes, 20 s lab time, alternating): 2.18x and 2.25x real
  time without it, 2.43x and 2.48x with it, CPU per node 5-10 % less; scripts/benchmark.py
  in one hour, with and without: six processes 2.50x / 2.24x (README, run D).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="rths_loop_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>20000000</nanosec>
      </nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
