within GridSync;
package Blocks "Causal control blocks written with connectors (connect(a.y, b.u))"
  connector RealInput = input Real "Real input signal";
  connector RealOutput = output Real "Real output signal";
  connector BooleanInput = input Boolean "Boolean input signal";
  connector BooleanOutput = output Boolean "Boolean output signal";
  connector IntegerInput = input Integer "Integer input signal";
  connector IntegerOutput = output Integer "Integer output signal";
end Blocks;
