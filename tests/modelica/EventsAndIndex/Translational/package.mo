within EventsAndIndex;
package Translational "One-dimensional mechanics in the Modelica Standard Library's style: flanges with a flow force"
end Translational;
