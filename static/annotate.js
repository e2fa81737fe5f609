// The session page's codes: the researcher marks the viewer's moment (or a
// span of steps from it) with a code of the study's code book and a note;
// codes are listed, edited and deleted here and drawn on the viewer's
// timeline. Talks to /admin/api/codebook and /admin/api/sessions/{id}/annotations.
(function () {
  const root = document.getElementById('viewer');
  const form = document.getElementById('annotation-form');
  if (!root || !form) return;
  const base = root.dataset.base || '';
  const sessionId = root.dataset.sessionId;
  const api = base + '/admin/api';
  const list = document.querySelector('#annotation-list tbody');
  const problem = document.getElementById('annotation-problem');
  const field = function (name) { return document.getElementById('annotation-' + name); };
  const submit = form.querySelector('button[type="submit"]');
  let annotations = [];
  let editing = null; // the id of the annotation the form edits, or null: a new one

  field('coder').value = localStorage.getItem('sophie-coder') || '';

  function esc(s) { return String(s).replace(/[&<>"']/g, function (c) { return '&#' + c.charCodeAt(0) + ';'; }); }

  function say(message) {
    problem.textContent = message || '';
    problem.hidden = !message;
  }

  async function call(method, path, body) {
    const init = { method: method, credentials: 'same-origin', headers: {} };
    if (body !== undefined) {
      init.headers['Content-Type'] = 'application/json';
      init.body = JSON.stringify(body);
    }
    const r = await fetch(api + path, init);
    if (r.status === 204) return null;
    const answer = await r.json().catch(function () { return {}; });
    if (!r.ok) throw new Error(answer.message || ('the server answered ' + r.status));
    return answer;
  }

  // The viewer (a module, loaded in parallel) once it is there.
  function withViewer(then) {
    if (window.sophieViewer) { then(window.sophieViewer); return; }
    setTimeout(function () { withViewer(then); }, 100);
  }

  function draw() {
    list.innerHTML = annotations.map(function (a) {
      return '<tr data-id="' + a.id + '"><td class="num"><a href="#" data-seek="' + a.step + '">' + a.step + '</a></td><td class="num">' + a.span +
        '</td><td class="num">' + (a.t_ms / 1000).toFixed(1) + '</td><td>' + esc(a.code) + '</td><td>' + esc(a.note) + '</td><td>' + esc(a.coder) +
        '</td><td><button type="button" data-edit="' + a.id + '">Edit</button> <button type="button" data-delete="' + a.id + '">Delete</button></td></tr>';
    }).join('');
    withViewer(function (v) {
      if (v.setMarks) v.setMarks(annotations.map(function (a) { return { step: a.step, span: a.span, label: a.code }; }));
    });
  }

  async function load() {
    try {
      const book = await call('GET', '/codebook');
      field('code').innerHTML = book.codes.map(function (c) {
        return '<option value="' + esc(c.code) + '" title="' + esc(c.description) + '">' + esc(c.code) + '</option>';
      }).join('');
      annotations = (await call('GET', '/sessions/' + encodeURIComponent(sessionId) + '/annotations')).annotations;
      draw();
    } catch (e) { say('The codes could not be loaded: ' + e.message); }
  }

  function reset() {
    editing = null;
    submit.textContent = 'Add code';
    field('note').value = '';
    field('span').value = '0';
  }

  form.addEventListener('submit', async function (e) {
    e.preventDefault();
    const body = {
      step: Number(field('step').value),
      span: Number(field('span').value || 0),
      code: field('code').value,
      note: field('note').value,
      coder: field('coder').value.trim(),
    };
    localStorage.setItem('sophie-coder', body.coder);
    try {
      if (editing === null) {
        annotations.push(await call('POST', '/sessions/' + encodeURIComponent(sessionId) + '/annotations', body));
      } else {
        const changed = await call('PATCH', '/annotations/' + editing, body);
        annotations = annotations.map(function (a) { return a.id === changed.id ? changed : a; });
      }
      annotations.sort(function (a, b) { return a.step - b.step || a.id - b.id; });
      say('');
      reset();
      draw();
    } catch (err) { say(err.message); }
  });

  list.addEventListener('click', async function (e) {
    const t = e.target;
    if (t.dataset.seek !== undefined) {
      e.preventDefault();
      withViewer(function (v) { v.viewer.seek_step(Number(t.dataset.seek)); });
    } else if (t.dataset.edit !== undefined) {
      const a = annotations.find(function (x) { return String(x.id) === t.dataset.edit; });
      editing = a.id;
      field('step').value = a.step;
      field('span').value = a.span;
      field('code').value = a.code;
      field('note').value = a.note;
      field('coder').value = a.coder;
      submit.textContent = 'Save code';
    } else if (t.dataset.delete !== undefined) {
      if (!window.confirm('Delete this code?')) return;
      try {
        await call('DELETE', '/annotations/' + t.dataset.delete);
        annotations = annotations.filter(function (x) { return String(x.id) !== t.dataset.delete; });
        if (String(editing) === t.dataset.delete) reset();
        draw();
      } catch (err) { say(err.message); }
    }
  });

  // The form's step follows the viewer's moment while no code is being edited.
  withViewer(function (v) {
    if (v.onMoment) {
      v.onMoment(function (moment) {
        if (editing === null && moment) field('step').value = moment.step;
      });
    }
  });
  load();
})();
