<launch>
  <!-- The paper's cyber-physical split: sensor (depth -> guidance) -> controller (SMC -> cmd_vel)
       -> robot (RosAria-compatible driver node). Default: closed loop in the simulated world,
       against `cpsnav emulate` on TCP (the sensor renders the synthetic camera at the emulator's
       true pose from its truth file).
         roslaunch cpsnav_ros split.launch                       (needs ROS_PACKAGE_PATH to hold ros/)
         rosservice call /RosAria/enable_motors                  (or enable:=true)
       Real robot: roslaunch cpsnav_ros split.launch emulator:=false port:=/dev/ttyUSB0 depth:=freenect://0
       In-process emulator: port:=emu:// depth:='sim:builtin:two_boxes' (open loop: a fixed camera)
       Loss at the node boundaries (Gilbert-Elliott, as cpsnav sim): loss_sensor:=10%/5 loss_cmd:=0.0222,0.2 -->
  <arg name="emulator" default="true"/>
  <arg name="emulator_port" default="8101"/>
  <arg name="truth" default="/tmp/cpsnav-truth-$(anon split).jsonl"/>
  <arg name="world" default="two_boxes"/>
  <arg name="world_file" default="$(find cpsnav_ros)/../../hil/worlds/two_boxes.yaml"/>
  <arg name="port" default="socket://127.0.0.1:$(arg emulator_port)"/>
  <arg name="depth" default=""/>
  <arg name="config" default=""/>
  <arg name="seed" default="0"/>
  <arg name="loss_sensor" default=""/>
  <arg name="loss_cmd" default=""/>
  <arg name="enable" default="false"/>
  <arg name="seconds" default=""/>
  <arg name="cmd_vel_timeout" default="0.5"/>  <!-- = loop.lease_s of the default config -->
  <arg name="lost_link_timeout" default="0.5"/>  <!-- the driver's default; more on an overloaded host -->

  <node if="$(arg emulator)" name="emulator" pkg="cpsnav_ros" type="cpsnav_emulate" required="true"
        args="--tcp 127.0.0.1:$(arg emulator_port) --world $(arg world_file) --truth $(arg truth)"/>

  <node name="RosAria" pkg="cpsnav_ros" type="cpsnav_node" args="ros --role robot" required="true">
    <param name="port" value="$(arg port)"/>
    <param name="cmd_vel_timeout" value="$(arg cmd_vel_timeout)"/>
    <param name="connect_timeout" value="15"/>
    <param name="lost_link_timeout" value="$(arg lost_link_timeout)"/>
  </node>

  <node name="cpsnav_sensor" pkg="cpsnav_ros" type="cpsnav_node" args="ros --role sensor">
    <param name="world" value="$(arg world)"/>
    <param name="config" value="$(arg config)"/>
    <param name="seed" value="$(arg seed)"/>
    <!-- both, always: a master keeps the parameters of an earlier launch -->
    <param name="truth" value="$(arg truth)" if="$(arg emulator)"/>
    <param name="truth" value="" unless="$(arg emulator)"/>
    <param name="depth" value="$(arg depth)" unless="$(arg emulator)"/>
    <param name="depth" value="" if="$(arg emulator)"/>
  </node>

  <node name="cpsnav_controller" pkg="cpsnav_ros" type="cpsnav_node" args="ros --role controller" output="screen">
    <param name="world" value="$(arg world)"/>
    <param name="config" value="$(arg config)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="loss_sensor" value="$(arg loss_sensor)"/>
    <param name="loss_cmd" value="$(arg loss_cmd)"/>
    <param name="enable" value="$(arg enable)"/>
    <param name="seconds" value="$(arg seconds)"/>
  </node>
</launch>
