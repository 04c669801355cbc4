within;
package ModifierScope "Modifiers whose right-hand side names a parameter of the enclosing model (MLS 7.2.4)"
end ModifierScope;
