<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Crash" guid="{0f3c2a61-9d7e-4c55-a1b2-c0ffee000011}"
  description="y = t, failing at fault_at as mode says (the runner's isolation test FMU)"
  generationTool="hand-written C" numberOfEventIndicators="0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Crash" canHandleVariableCommunicationStepSize="true"/>
  <LogCategories>
    <Category name="logStatusWarning"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="exact" description="= t">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="fault_at" valueReference="1" causality="parameter" variability="fixed" initial="exact" description="when to fail [s]">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="mode" valueReference="0" causality="parameter" variability="fixed" initial="exact" description="0 none, 1 SIGSEGV, 2 abort, 3 exit(3), 4 hang">
      <Integer start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
