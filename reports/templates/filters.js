/* Client-side filters of the checks table by verdict and stage. The selection is kept in the
   URL fragment (#verdict=fail&stage=matrix_form) so a filtered view can be linked to. */
(function () {
  "use strict";
  var verdictSelect = document.getElementById("filter-verdict");
  var stageSelect = document.getElementById("filter-stage");
  var countOutput = document.getElementById("filter-count");
  var rows = document.querySelectorAll("#checks-table tbody tr");

  function apply() {
    var shown = 0;
    rows.forEach(function (row) {
      var visible = (!verdictSelect.value || row.dataset.verdict === verdictSelect.value) &&
                    (!stageSelect.value || row.dataset.stage === stageSelect.value);
      row.classList.toggle("hidden", !visible);
      if (visible) { shown += 1; }
    });
    countOutput.textContent = shown + " of " + rows.length + " shown";
  }

  function select(element, value) {
    var known = Array.prototype.some.call(element.options, function (option) {
      return option.value === value;
    });
    element.value = known ? value : "";
  }

  function readFragment() {
    var parameters = new URLSearchParams(window.location.hash.slice(1));
    select(verdictSelect, parameters.get("verdict") || "");
    select(stageSelect, parameters.get("stage") || "");
    apply();
  }

  function writeFragment() {
    var parameters = new URLSearchParams();
    if (verdictSelect.value) { parameters.set("verdict", verdictSelect.value); }
    if (stageSelect.value) { parameters.set("stage", stageSelect.value); }
    history.replaceState(null, "", "#" + parameters.toString());
    apply();
  }

  verdictSelect.addEventListener("change", writeFragment);
  stageSelect.addEventListener("change", writeFragment);
  window.addEventListener("hashchange", readFragment);
  readFragment();
}());
