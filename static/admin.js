// The admin overview's live activity: polls /admin/api/overview and
// refreshes the numbers in place. A file of its own, not an inline script:
// the Content-Security-Policy runs scripts from this origin's files only.
(function () {
  // The study's path prefix behind a reverse proxy ("" without one), from the page.
  const meta = document.querySelector('meta[name="sophie-base"]');
  const base = meta ? meta.content : '';
  function cells(values) {
    return values.map(function (v) { return '<td class="num">' + esc(v) + '</td>'; }).join('');
  }
  function esc(s) { return String(s).replace(/[&<>"']/g, function (c) { return '&#' + c.charCodeAt(0) + ';'; }); }
  async function refresh() {
    try {
      const r = await fetch(base + '/admin/api/overview', { credentials: 'same-origin' });
      if (!r.ok) return;
      const o = await r.json();
      document.getElementById('completed').textContent = o.completed;
      document.getElementById('active-now').textContent = o.active_now;
      document.getElementById('updated').textContent = o.now;
      document.querySelector('#by-stage tbody').innerHTML = o.conditions.map(function (c) {
        return '<tr><td>' + esc(c.condition) + '</td>' + cells(c.by_stage.concat([c.total])) + '</tr>';
      }).join('');
      document.querySelector('#funnel tbody').innerHTML = o.conditions.map(function (c) {
        const f = c.funnel, a = c.abandoned;
        return '<tr><td>' + esc(c.condition) + '</td>' + cells([f.consented, f.started, f.tested, f.surveyed, c.active, a.consented, a.training, a.testing, c.completion]) + '</tr>';
      }).join('');
      document.querySelector('#assignments tbody').innerHTML = o.recent_assignments.map(function (a) {
        return '<tr>' + [a.assigned_at, a.session_id, a.policy, a.counts, a.candidates].map(function (v) { return '<td>' + esc(v) + '</td>'; }).join('') +
          '<td class="num">' + esc(a.draw) + '</td><td>' + esc(a.condition) + '</td></tr>';
      }).join('');
    } catch (e) { /* the next poll tries again */ }
  }
  if (document.getElementById('by-stage')) setInterval(refresh, 5000);
})();

// "Copy" beside the study URL: selects the field and copies it (the field
// stays selectable by hand where the clipboard is not allowed).
(function () {
  document.querySelectorAll('button[data-copy]').forEach(function (button) {
    button.addEventListener('click', function () {
      const field = document.getElementById(button.dataset.copy);
      if (!field) return;
      field.select();
      if (navigator.clipboard) {
        navigator.clipboard.writeText(field.value).then(function () { button.textContent = 'Copied'; }, function () {});
      }
    });
  });
})();
