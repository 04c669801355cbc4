within ;
package PackagingLib "A library for PackagingTests, given to dipc build with --library"
  constant Real g_n(final unit = "m/s2") = 9.80665 "Standard acceleration of gravity (3rd CGPM, 1901)";
end PackagingLib;
