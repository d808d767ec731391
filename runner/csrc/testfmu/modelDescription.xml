<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Lag" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="First-order lag T x' = u - x (the runner's test FMU)" generationTool="hand-written C"
  numberOfEventIndicators="1" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="Lag"/>
  <CoSimulation modelIdentifier="Lag" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logAll"/>
    <Category name="logError"/>
    <Category name="logStatusDiscard"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="5" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="exact" description="state">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="local" variability="continuous" initial="calculated">
      <Real unit="1/s" derivative="1"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input" variability="continuous" description="input">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="T" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="time constant">
      <Real unit="s" start="1"/>
    </ScalarVariable>
    <ScalarVariable name="h_max" valueReference="4" causality="parameter" variability="tunable" initial="exact">
      <Real unit="s" start="1e300"/>
    </ScalarVariable>
    <ScalarVariable name="n_steps" valueReference="0" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="flag" valueReference="0" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="label" valueReference="0" causality="parameter" variability="fixed" initial="exact">
      <String start="lag"/>
    </ScalarVariable>
    <ScalarVariable name="trace" valueReference="1" causality="parameter" variability="fixed" initial="exact">
      <String start=""/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="6"/>
    </Outputs>
    <Derivatives>
      <Unknown index="2"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="2"/>
      <Unknown index="6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
