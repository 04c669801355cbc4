/* The appendix of every check: rows come from the compact data in #checks-data (failures
   first; JSON, gzipped and base64-encoded) and are drawn one page at a time, so a report of
   10,000 scenarios opens at once.
   The filters and the page are kept in the URL fragment
   (#verdict=fail&stage=matrix_form&fmu=...&q=theta1&page=2) so that a view can be linked to. */
(function () {
  "use strict";
  var PAGE_ROWS = 100;
  var strings = [];
  var rows = [];
  var controls = {
    verdict: document.getElementById("filter-verdict"),
    stage: document.getElementById("filter-stage"),
    fmu: document.getElementById("filter-fmu"),
    q: document.getElementById("filter-text")
  };
  var body = document.querySelector("#checks-table tbody");
  var pageInfo = document.getElementById("page-info");
  var countOutput = document.getElementById("filter-count");
  var previous = document.getElementById("page-previous");
  var next = document.getElementById("page-next");
  var page = 1;
  var selected = [];

  function escape(text) {
    return String(text).replace(/[&<>"]/g, function (c) {
      return {"&": "&amp;", "<": "&lt;", ">": "&gt;", "\"": "&quot;"}[c];
    });
  }

  function matches(row) {
    var query = controls.q.value.toLowerCase();
    return (!controls.verdict.value || strings[row[0]] === controls.verdict.value) &&
           (!controls.stage.value || strings[row[1]] === controls.stage.value) &&
           (!controls.fmu.value || strings[row[4]] === controls.fmu.value) &&
           (!query || (strings[row[2]] + " " + strings[row[3]]).toLowerCase().indexOf(query) >= 0);
  }

  function draw() {
    var pages = Math.max(1, Math.ceil(selected.length / PAGE_ROWS));
    page = Math.min(Math.max(1, page), pages);
    var html = [];
    selected.slice((page - 1) * PAGE_ROWS, page * PAGE_ROWS).forEach(function (row) {
      var verdict = strings[row[0]];
      html.push("<tr data-verdict=\"" + escape(verdict) + "\" data-stage=\"" + escape(strings[row[1]]) +
                "\" data-fmu=\"" + escape(strings[row[4]]) + "\"><td><span class=\"badge badge-" +
                escape(verdict) + "\">" + escape(verdict) + "</span></td><td>" + escape(strings[row[1]]) +
                "</td><td class=\"term\">" + escape(strings[row[2]]) + "</td><td>" + escape(strings[row[3]]) +
                "</td><td>" + escape(strings[row[4]]) + "</td><td class=\"term\">" + escape(row[5]) +
                "</td><td class=\"term\">" + escape(row[6]) + "</td><td>" + escape(strings[row[7]]) +
                "</td><td>" + escape(row[8]) + "</td></tr>");
    });
    body.innerHTML = html.join("");
    pageInfo.textContent = "page " + page + " of " + pages;
    countOutput.textContent = selected.length + " of " + rows.length + " shown";
    previous.disabled = page <= 1;
    next.disabled = page >= pages;
  }

  function apply() {
    selected = rows.filter(matches);
    draw();
  }

  function choose(element, value) {
    if (element.tagName === "SELECT") {
      var known = Array.prototype.some.call(element.options, function (option) {
        return option.value === value;
      });
      element.value = known ? value : "";
    } else {
      element.value = value;
    }
  }

  function readFragment() {
    var parameters = new URLSearchParams(window.location.hash.slice(1));
    Object.keys(controls).forEach(function (key) { choose(controls[key], parameters.get(key) || ""); });
    page = parseInt(parameters.get("page") || "1", 10) || 1;
    apply();
  }

  function writeFragment() {
    var parameters = new URLSearchParams();
    Object.keys(controls).forEach(function (key) {
      if (controls[key].value) { parameters.set(key, controls[key].value); }
    });
    if (page > 1) { parameters.set("page", String(page)); }
    history.replaceState(null, "", "#" + parameters.toString());
  }

  Object.keys(controls).forEach(function (key) {
    controls[key].addEventListener(key === "q" ? "input" : "change", function () {
      page = 1;
      writeFragment();
      apply();
    });
  });
  previous.addEventListener("click", function () { page -= 1; writeFragment(); draw(); });
  next.addEventListener("click", function () { page += 1; writeFragment(); draw(); });
  function inflate(encoded) {
    var binary = atob(encoded);
    var bytes = new Uint8Array(binary.length);
    for (var i = 0; i < binary.length; i += 1) { bytes[i] = binary.charCodeAt(i); }
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).text();
  }

  window.addEventListener("hashchange", function () {
    // A link to a section ("#sweeps") keeps the filters; a view ("#verdict=fail") sets them.
    if (window.location.hash.indexOf("=") >= 0) { readFragment(); }
  });
  countOutput.textContent = "reading the checks…";
  inflate(document.getElementById("checks-data").textContent.trim()).then(function (text) {
    var data = JSON.parse(text);
    strings = data.strings;
    rows = data.rows;
    readFragment();
  });
}());
