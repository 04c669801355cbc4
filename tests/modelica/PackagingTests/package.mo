within ;
package PackagingTests "Small models for types, libraries, the FMI model description and dipc build"
  constant Real rateScale = 1 "A package constant used in an equation";
  type Rate = Real(final unit = "1/s", final quantity = "Rate", min = 0, max = 10, nominal = 0.5);
end PackagingTests;
