// Posts the page's form marked `data-autosubmit` once, as the page loads
// (MTurk's answer to an ExternalQuestion); its button does the same
// without JavaScript.
(function () {
  const form = document.querySelector("form[data-autosubmit]");
  if (form && !form.dataset.submitted) {
    form.dataset.submitted = "yes";
    form.submit();
  }
})();
