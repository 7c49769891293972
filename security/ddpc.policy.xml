<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 policy of a ddpc loop in the root namespace (docs/security.md):
     ros2 security generate_artifacts -k KEYSTORE -p security/ddpc.policy.xml
     Only controller_node may publish flows, only the plant nodes levels, only estimator_node weights;
     "operator" is the enclave of whoever may change setpoints (ddpc.py setpoint, ros2 topic pub).
     For a namespaced loop, set ns="/tank1" on every profile (or copy the enclaves per namespace). -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/ddpc/plant_node">
      <profiles>
        <profile ns="/" node="plant_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>levels</topic>
            <topic>plant/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>flows</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ddpc/quadruple_tank_node">
      <profiles>
        <profile ns="/" node="quadruple_tank_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>levels</topic>
            <topic>plant/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>flows</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ddpc/estimator_node">
      <profiles>
        <profile ns="/" node="estimator_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>weights</topic>
            <topic>estimator/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>levels</topic>
            <topic>flows</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ddpc/controller_node">
      <profiles>
        <profile ns="/" node="controller_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>flows</topic>
            <topic>reference</topic>
            <topic>controller/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>levels</topic>
            <topic>weights</topic>
            <topic>plant/diagnostics</topic>
            <topic>setpoint</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ddpc/recorder">
      <profiles>
        <profile ns="/" node="recorder">
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics subscribe="ALLOW">
            <topic>levels</topic>
            <topic>flows</topic>
            <topic>weights</topic>
            <topic>reference</topic>
            <topic>setpoint</topic>
            <topic>plant/diagnostics</topic>
            <topic>estimator/diagnostics</topic>
            <topic>controller/diagnostics</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ddpc/operator">
      <profiles>
        <profile ns="/" node="operator">
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
          <topics publish="ALLOW" subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>setpoint</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
