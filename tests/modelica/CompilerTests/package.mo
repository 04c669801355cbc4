within;
package CompilerTests "One small model per feature of the supported Modelica subset, for tests/test_modelica_compiler.py"
end CompilerTests;
