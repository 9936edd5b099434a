<?xml version="1.0" encoding="UTF-8"?>
<!--
  SROS2 access-control policy of the termes team: one enclave per node process.

  Generate keys and signed permissions from it (docs/security.md):
    ros2 security create_keystore keystore
    ros2 security generate_artifacts -k keystore -p config/sros2/policy.xml
  then start each node process with its enclave (the ROS argument "enclave", see
  docs/security.md).

  Format: sros2 policy version 0.2.0 (sros2/policy/schemas/policy.xsd). Names are the ones in
  termes_ros/nodes/common.py; test/test_faults_policy.py checks that every one of them is here.
  Add a context /termes/robotN (ns /robotN) for every further robot.
-->
<policy version="0.2.0">
  <contexts>
    <!-- planner: plans, publishes the plan (latched), serves the Build action -->
    <context path="/termes/planner">
      <profiles>
        <profile ns="/" node="planner">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics publish="ALLOW">
            <topic>/termes/plan</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/termes/progress</topic>
          </topics>
          <actions execute="ALLOW">
            <action>/termes/build</action>
          </actions>
        </profile>
      </profiles>
    </context>
    <!-- coordinator: serves the robots, retires lost robots in the world -->
    <context path="/termes/coordinator">
      <profiles>
        <profile ns="/" node="coordinator">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics subscribe="ALLOW">
            <topic>/termes/plan</topic>
            <topic>/termes/world/state</topic>
            <topic>/termes/action_counts</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>/termes/progress</topic>
            <topic>/termes/batches</topic>
            <topic>/termes/schedule</topic>
            <topic>/diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>/termes/coordinator/register</service>
            <service>/termes/coordinator/heartbeat</service>
            <service>/termes/coordinator/claim</service>
            <service>/termes/coordinator/report</service>
            <service>/termes/coordinator/reset</service>
          </services>
          <services request="ALLOW">
            <service>/termes/world/action</service>
          </services>
        </profile>
      </profiles>
    </context>
    <!-- world: the simulated ground truth -->
    <context path="/termes/world">
      <profiles>
        <profile ns="/" node="world">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics subscribe="ALLOW">
            <topic>/termes/plan</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>/termes/world/state</topic>
            <topic>/termes/world/markers</topic>
            <topic>/termes/world/motions</topic>
            <topic>/diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>/termes/world/action</service>
            <service>/termes/world/step</service>
          </services>
        </profile>
      </profiles>
    </context>
    <!-- robot1: an agent may call the coordinator and the world, never reset the build -->
    <context path="/termes/robot1">
      <profiles>
        <profile ns="/robot1" node="agent">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics publish="ALLOW">
            <topic>/robot1/state</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/termes/action_counts</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/termes/schedule</topic>
            <topic>/termes/plan</topic>
            <topic>/termes/world/state</topic>
          </topics>
          <services request="ALLOW">
            <service>/termes/coordinator/register</service>
            <service>/termes/coordinator/heartbeat</service>
            <service>/termes/coordinator/claim</service>
            <service>/termes/coordinator/report</service>
            <service>/termes/world/action</service>
            <service>/termes/world/step</service>
          </services>
        </profile>
      </profiles>
    </context>
    <!-- robot2: an agent may call the coordinator and the world, never reset the build -->
    <context path="/termes/robot2">
      <profiles>
        <profile ns="/robot2" node="agent">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics publish="ALLOW">
            <topic>/robot2/state</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/termes/action_counts</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/termes/schedule</topic>
            <topic>/termes/plan</topic>
            <topic>/termes/world/state</topic>
          </topics>
          <services request="ALLOW">
            <service>/termes/coordinator/register</service>
            <service>/termes/coordinator/heartbeat</service>
            <service>/termes/coordinator/claim</service>
            <service>/termes/coordinator/report</service>
            <service>/termes/world/action</service>
            <service>/termes/world/step</service>
          </services>
        </profile>
      </profiles>
    </context>
    <!-- robot3: an agent may call the coordinator and the world, never reset the build -->
    <context path="/termes/robot3">
      <profiles>
        <profile ns="/robot3" node="agent">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics publish="ALLOW">
            <topic>/robot3/state</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/termes/action_counts</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/termes/schedule</topic>
            <topic>/termes/plan</topic>
            <topic>/termes/world/state</topic>
          </topics>
          <services request="ALLOW">
            <service>/termes/coordinator/register</service>
            <service>/termes/coordinator/heartbeat</service>
            <service>/termes/coordinator/claim</service>
            <service>/termes/coordinator/report</service>
            <service>/termes/world/action</service>
            <service>/termes/world/step</service>
          </services>
        </profile>
      </profiles>
    </context>
    <!-- robot4: an agent may call the coordinator and the world, never reset the build -->
    <context path="/termes/robot4">
      <profiles>
        <profile ns="/robot4" node="agent">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics publish="ALLOW">
            <topic>/robot4/state</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/termes/action_counts</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/termes/schedule</topic>
            <topic>/termes/plan</topic>
            <topic>/termes/world/state</topic>
          </topics>
          <services request="ALLOW">
            <service>/termes/coordinator/register</service>
            <service>/termes/coordinator/heartbeat</service>
            <service>/termes/coordinator/claim</service>
            <service>/termes/coordinator/report</service>
            <service>/termes/world/action</service>
            <service>/termes/world/step</service>
          </services>
        </profile>
      </profiles>
    </context>
    <!-- termes team / bench observer: reads everything, writes nothing -->
    <context path="/termes/observer">
      <profiles>
        <profile ns="/" node="team_observer">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics subscribe="ALLOW">
            <topic>/termes/plan</topic>
            <topic>/termes/batches</topic>
            <topic>/termes/progress</topic>
            <topic>/termes/world/state</topic>
            <topic>/termes/world/motions</topic>
            <topic>/robot*/state</topic>
            <topic>/diagnostics</topic>
          </topics>
        </profile>
      </profiles>
    </context>
    <!-- operator tools (ros2 service call, ros2 action send_goal, RViz): the only enclave that
         may reset a build or send a Build goal -->
    <context path="/termes/operator">
      <profiles>
        <profile ns="/" node="operator">
          <!-- what every rclpy node needs: logging, parameters, type descriptions -->
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <topics subscribe="ALLOW">
            <topic>/termes/progress</topic>
            <topic>/termes/batches</topic>
            <topic>/termes/schedule</topic>
            <topic>/termes/action_counts</topic>
            <topic>/termes/world/state</topic>
            <topic>/termes/world/markers</topic>
            <topic>/diagnostics</topic>
          </topics>
          <services request="ALLOW">
            <service>/termes/coordinator/reset</service>
          </services>
          <actions call="ALLOW">
            <action>/termes/build</action>
          </actions>
        </profile>
      </profiles>
    </context>
  </contexts>
</policy>
