//! Files shaped like those of other exporters, written by hand for these tests.

/// Shaped like an OpenModelica 2.0 export: attributes one per line, generationTool,
/// numberOfEventIndicators, VendorAnnotations, Annotations inside ScalarVariable, comments,
/// explicit causality="local", entity-escaped descriptions, padded dependency lists.
pub const OPENMODELICA: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  fmiVersion="2.0"
  modelName="Tests.BouncingBall"
  guid="{8c4e810f-3df3-4a00-8276-176fa3c9f9e0}"
  description="ball &amp; floor, &quot;elastic&quot; &#x3c;contact&#62;"
  generationTool="OpenModelica Compiler OMCompiler v1.22.1"
  generationDateAndTime="2024-03-05T09:12:44Z"
  variableNamingConvention="structured"
  numberOfEventIndicators="2"
  omcExtraAttribute="ignored">
  <ModelExchange
    modelIdentifier="Tests_BouncingBall">
    <SourceFiles>
      <File name="Tests_BouncingBall.c" />
      <File name="Tests_BouncingBall_functions.c" />
    </SourceFiles>
  </ModelExchange>
  <CoSimulation
    modelIdentifier="Tests_BouncingBall"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously = "false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    >
    <SourceFiles>
      <File name="Tests_BouncingBall.c" />
    </SourceFiles>
  </CoSimulation>
  <LogCategories>
    <Category name="logEvents" description="logEvents" />
    <Category name="logSingularLinearSystems" />
    <Category name="logStatusError" description="logStatusError" />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="3.0" tolerance="1e-06" stepSize="0.006"/>
  <VendorAnnotations>
    <Tool name="OpenModelica Compiler OMCompiler v1.22.1">
      <Annotations>
        <Annotation name="solver" value="dassl"/>
      </Annotations>
    </Tool>
  </VendorAnnotations>
  <ModelVariables>
  <!-- Index of variable = "1" -->
  <ScalarVariable
    name="h"
    valueReference="0"
    description="height of the ball"
    variability="continuous"
    causality="local"
    initial="exact">
    <Real start="1.0"/>
    <Annotations>
      <Tool name="OpenModelica">
        <Data isProtected="false" hideResult="false" />
      </Tool>
    </Annotations>
  </ScalarVariable>
  <!-- Index of variable = "2" -->
  <ScalarVariable
    name="v"
    valueReference="1"
    description="velocity,&#10;positive upwards"
    variability="continuous"
    causality="local"
    initial="exact">
    <Real start="0.0" reinit="true"/>
  </ScalarVariable>
  <!-- Index of variable = "3" -->
  <ScalarVariable
    name="der(h)"
    valueReference="2"
    variability="continuous"
    causality="local"
    initial="calculated">
    <Real derivative="1"/>
  </ScalarVariable>
  <!-- Index of variable = "4" -->
  <ScalarVariable
    name="der(v)"
    valueReference="3"
    variability="continuous"
    causality="local"
    initial="calculated">
    <Real derivative="2"/>
  </ScalarVariable>
  <!-- Index of variable = "5" -->
  <ScalarVariable
    name="e"
    valueReference="4"
    description="coefficient of restitution"
    variability="fixed"
    causality="parameter"
    initial="exact">
    <Real start="0.8"/>
  </ScalarVariable>
  <!-- Index of variable = "6" -->
  <ScalarVariable
    name="g"
    valueReference="5"
    variability="fixed"
    causality="parameter"
    initial="exact">
    <Real start="9.81"/>
  </ScalarVariable>
  <!-- Index of variable = "7" -->
  <ScalarVariable
    name="n_bounce"
    valueReference="0"
    variability="discrete"
    causality="local"
    initial="exact">
    <Integer start="0"/>
  </ScalarVariable>
  <!-- Index of variable = "8" -->
  <ScalarVariable
    name="flying"
    valueReference="0"
    variability="discrete"
    causality="local"
    initial="exact">
    <Boolean start="true"/>
  </ScalarVariable>
  <!-- Index of variable = "9" -->
  <ScalarVariable
    name="impact"
    valueReference="1"
    causality="local">
    <Boolean/>
  </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Derivatives>
      <Unknown index="3" dependencies=" 2 " dependenciesKind="dependent" />
      <Unknown index="4" dependencies="" dependenciesKind="" />
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="2" dependenciesKind="dependent" />
      <Unknown index="4" dependencies="
         5	6 " dependenciesKind="dependent  dependent" />
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#;

/// Shaped like a Dymola export: UnitDefinitions with DisplayUnits, TypeDefinitions from the
/// Modelica Standard Library, variables with declaredType and displayUnit, large value
/// references, "Index for next variable" comments, integers written without a decimal point.
pub const DYMOLA: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="Drive.Inertia"
  guid="{b3a2e39a-3a1d-4c2b-9b51-7c4a1de0a5f2}"
  description="Rotating inertia driven by a torque"
  version="1.4"
  generationTool="Dymola Version 2023x (64-bit), 2022-10-07"
  generationDateAndTime="2023-03-01T10:00:00Z"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <ModelExchange
    modelIdentifier="Drive_Inertia"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="true">
  </ModelExchange>
  <UnitDefinitions>
    <Unit
      name="Hz">
      <BaseUnit
        s="-1"/>
    </Unit>
    <Unit
      name="K">
      <BaseUnit
        K="1"/>
      <DisplayUnit
        name="degC"
        offset="-273.15"/>
    </Unit>
    <Unit
      name="N.m">
      <BaseUnit
        kg="1"
        m="2"
        s="-2"/>
    </Unit>
    <Unit
      name="rad">
      <BaseUnit
        rad="1"/>
      <DisplayUnit
        name="deg"
        factor="57.29577951308232"/>
    </Unit>
    <Unit
      name="rad/s">
      <BaseUnit
        s="-1"
        rad="1"/>
      <DisplayUnit
        name="rpm"
        factor="9.549296585513721"/>
    </Unit>
    <Unit
      name="rad/s2">
      <BaseUnit
        s="-2"
        rad="1"/>
    </Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType
      name="Modelica.Blocks.Types.Init">
      <Enumeration>
        <Item name="NoInit"
          value="1"
          description="No initialization (start values are used as guess values with fixed=false)"/>
        <Item name="SteadyState"
          value="2"
          description="Steady state initialization (derivatives of states are zero)"/>
        <Item name="InitialState"
          value="3"
          description="Initialization with initial states"/>
      </Enumeration>
    </SimpleType>
    <SimpleType
      name="Modelica.SIunits.Angle">
      <Real
        quantity="Angle"
        unit="rad"
        displayUnit="deg"/>
    </SimpleType>
    <SimpleType
      name="Modelica.SIunits.AngularAcceleration">
      <Real
        quantity="AngularAcceleration"
        unit="rad/s2"/>
    </SimpleType>
    <SimpleType
      name="Modelica.SIunits.AngularVelocity">
      <Real
        quantity="AngularVelocity"
        unit="rad/s"/>
    </SimpleType>
    <SimpleType
      name="Modelica.SIunits.Temperature">
      <Real
        quantity="ThermodynamicTemperature"
        unit="K"
        displayUnit="degC"
        min="0.0"
        nominal="300.0"/>
    </SimpleType>
    <SimpleType
      name="Modelica.SIunits.Torque">
      <Real
        quantity="Torque"
        unit="N.m"/>
    </SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0.0"
    stopTime="1.5"
    tolerance="0.0001"/>
  <ModelVariables>
    <!-- Index for next variable = 1 -->
    <ScalarVariable
      name="freqHz"
      valueReference="16777216"
      description="Frequency of the torque"
      causality="parameter"
      variability="tunable">
      <Real
        unit="Hz"
        start="0.2"/>
    </ScalarVariable>
    <!-- Index for next variable = 2 -->
    <ScalarVariable
      name="T_amb"
      valueReference="16777217"
      causality="parameter"
      variability="fixed">
      <Real
        declaredType="Modelica.SIunits.Temperature"
        start="293.15"/>
    </ScalarVariable>
    <!-- Index for next variable = 3 -->
    <ScalarVariable
      name="J1.phi"
      valueReference="33554432"
      description="Absolute rotation angle of component"
      initial="exact">
      <Real
        declaredType="Modelica.SIunits.Angle"
        start="0"/>
    </ScalarVariable>
    <!-- Index for next variable = 4 -->
    <ScalarVariable
      name="J1.w"
      valueReference="33554433"
      description="Absolute angular velocity of component (= der(phi))"
      initial="exact">
      <Real
        declaredType="Modelica.SIunits.AngularVelocity"
        displayUnit="rpm"
        start="10"/>
    </ScalarVariable>
    <!-- Index for next variable = 5 -->
    <ScalarVariable
      name="der(J1.phi)"
      valueReference="587202560"
      description="der(Absolute rotation angle of component)">
      <Real
        unit="rad/s"
        derivative="3"/>
    </ScalarVariable>
    <!-- Index for next variable = 6 -->
    <ScalarVariable
      name="der(J1.w)"
      valueReference="587202561"
      description="der(Absolute angular velocity of component (= der(phi)))">
      <Real
        declaredType="Modelica.SIunits.AngularAcceleration"
        derivative="4"/>
    </ScalarVariable>
    <!-- Index for next variable = 7 -->
    <ScalarVariable
      name="tau"
      valueReference="335544320"
      description="Torque on the flange"
      causality="output">
      <Real
        declaredType="Modelica.SIunits.Torque"/>
    </ScalarVariable>
    <!-- Index for next variable = 8 -->
    <ScalarVariable
      name="init"
      valueReference="100663296"
      causality="parameter"
      variability="fixed">
      <Enumeration
        declaredType="Modelica.Blocks.Types.Init"
        start="3"/>
    </ScalarVariable>
    <!-- Index for next variable = 9 -->
    <ScalarVariable
      name="tau_load"
      valueReference="352321536"
      causality="input">
      <Real
        unit="N.m"
        start="0"/>
    </ScalarVariable>
    <!-- Index for next variable = 10 -->
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="7"
        dependencies="3 4 9"
        dependenciesKind="dependent dependent constant"/>
    </Outputs>
    <Derivatives>
      <Unknown index="5"
        dependencies="4"
        dependenciesKind="constant"/>
      <Unknown index="6"
        dependencies="3 4 9"
        dependenciesKind="dependent dependent constant"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="5"
        dependencies="4"/>
      <Unknown index="6"
        dependencies="1 3 4 9"/>
      <Unknown index="7"
        dependencies="1 3 4 9"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#;

/// Shaped like the Modelica Reference-FMUs' BouncingBall (FMI 2.0): both interfaces with
/// CoSimulation first, units and declared types, an independent time variable, derivatives,
/// InitialUnknowns, a constant, Unknowns without dependencies.
pub const BOUNCING_BALL: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="BouncingBall"
  description="A ball dropped from 1 m, bouncing on the floor"
  guid="{1AE5E10D-9521-4DE3-80B9-D0EAAA7D5AF1}"
  numberOfEventIndicators="1">

  <CoSimulation
    modelIdentifier="BouncingBall"
    canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true">
    <SourceFiles>
      <File name="all.c"/>
    </SourceFiles>
  </CoSimulation>

  <ModelExchange
    modelIdentifier="BouncingBall"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true">
    <SourceFiles>
      <File name="all.c"/>
    </SourceFiles>
  </ModelExchange>

  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <SimpleType name="Position">
      <Real quantity="Position" unit="m"/>
    </SimpleType>
    <SimpleType name="Velocity">
      <Real quantity="Velocity" unit="m/s"/>
    </SimpleType>
    <SimpleType name="Acceleration">
      <Real quantity="Acceleration" unit="m/s2"/>
    </SimpleType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Log events"/>
    <Category name="logStatusError" description="Log error messages"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="3" stepSize="1e-2"/>

  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="h" valueReference="1" causality="output" variability="continuous" initial="exact" description="Position of the ball">
      <Real start="1" declaredType="Position"/>
    </ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="2" causality="local" variability="continuous" initial="calculated" description="Derivative of h">
      <Real derivative="2" declaredType="Velocity"/>
    </ScalarVariable>
    <ScalarVariable name="v" valueReference="3" causality="output" variability="continuous" initial="exact" description="Velocity of the ball">
      <Real start="0" reinit="true" declaredType="Velocity"/>
    </ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated" description="Derivative of v">
      <Real derivative="4" declaredType="Acceleration"/>
    </ScalarVariable>
    <ScalarVariable name="g" valueReference="5" causality="parameter" variability="fixed" initial="exact" description="Gravity acting on the ball">
      <Real start="-9.81" declaredType="Acceleration"/>
    </ScalarVariable>
    <ScalarVariable name="e" valueReference="6" causality="parameter" variability="tunable" initial="exact" description="Coefficient of restitution">
      <Real start="0.7" min="0.5" max="1"/>
    </ScalarVariable>
    <ScalarVariable name="v_min" valueReference="7" variability="constant" initial="exact" description="Velocity below which the ball stops bouncing">
      <Real start="0.1" declaredType="Velocity"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
      <Unknown index="4"/>
    </Outputs>
    <Derivatives>
      <Unknown index="3"/>
      <Unknown index="5"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="5"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
"#;
