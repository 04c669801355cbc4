within ;
package EventsAndIndex "Test models of the compiler's index reduction and events"
  annotation(Documentation(info = "<html><p>Small models, each checked against an independent
reference by tests/test_index_reduction.py and tests/test_events.py.</p></html>"));
end EventsAndIndex;
