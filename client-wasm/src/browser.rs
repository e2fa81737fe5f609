//! The browser: the only module that calls web-sys. It builds the game's
//! DOM inside `#game`, implements the clock, storage and network ports with
//! `performance.now()`, `localStorage` and `fetch` (`keepalive` for the
//! page's last words), queues DOM
//! events for the game, runs the `requestAnimationFrame` loop and paints the
//! scene's display list on the canvas. It also hosts the researcher's
//! viewer (`start_viewer`, built with the `viewer` feature only), which paints
//! the same scene and sends nothing.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use serde_json::json;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use wasm_bindgen_futures::JsFuture;
use web_sys::{
    CanvasRenderingContext2d, Document, HtmlAnchorElement, HtmlButtonElement, HtmlCanvasElement, HtmlElement,
    Performance, PointerEvent, RequestCache, RequestCredentials, RequestInit, Window,
};

use crate::game::{Button, Game, GameStage, Input, Ui};
use crate::ports::{Clock, NetError, Network, Reply, Request, Response, Storage};
use crate::scene::{self, Align, Cmd, Rgba};
use crate::session::PageData;
use crate::strings::Strings;
use crate::teach::Key;

type Queue = Rc<RefCell<VecDeque<Input>>>;

/// The animation-frame callback, which schedules itself again.
type FrameCallback = Rc<RefCell<Option<Closure<dyn FnMut(f64)>>>>;

fn window() -> Window {
    web_sys::window().expect("a browser window")
}

struct WebClock(Performance);

impl Clock for WebClock {
    fn now_ms(&self) -> f64 {
        self.0.now()
    }
}

/// `localStorage`, or nothing where the browser refuses it (the game then
/// keeps unacknowledged events in memory only).
struct WebStorage(Option<web_sys::Storage>);

impl Storage for WebStorage {
    fn get(&self, key: &str) -> Option<String> {
        self.0.as_ref()?.get_item(key).ok().flatten()
    }

    fn set(&mut self, key: &str, value: &str) -> bool {
        self.0.as_ref().is_some_and(|s| s.set_item(key, value).is_ok())
    }

    fn remove(&mut self, key: &str) {
        if let Some(s) = &self.0 {
            let _ = s.remove_item(key);
        }
    }
}

/// `fetch` for requests (answers go into the input queue), and for the
/// page's last words a `fetch` with `keepalive`, which the browser delivers
/// even while the page goes away. Not `navigator.sendBeacon`: it cannot say
/// `Content-Type: application/json`, and the server refuses a body that
/// declares another type.
struct WebNetwork {
    session_url: String,
    queue: Queue,
}

impl Network for WebNetwork {
    fn send(&mut self, request: Request) {
        let to = request.kind();
        let queue = self.queue.clone();
        let (url, body) = match request {
            Request::GetSession => (self.session_url.clone(), None),
            Request::PostEvents { body, .. } => (format!("{}/events", self.session_url), Some(body)),
        };
        wasm_bindgen_futures::spawn_local(async move {
            let result = fetch(&url, body).await;
            queue
                .borrow_mut()
                .push_back(Input::Response(Response { to, result }));
        });
    }

    fn beacon(&mut self, body: &str) -> bool {
        let url = format!("{}/events", self.session_url);
        let Ok(init) = request_init(Some(body)) else {
            return false;
        };
        if js_sys::Reflect::set(&init, &JsValue::from_str("keepalive"), &JsValue::TRUE).is_err() {
            return false;
        }
        // Nobody waits for the answer; the future only keeps a refusal (e.g.
        // over the browser's keepalive quota) from being an unhandled
        // rejection. The batch stays stored, and a reload resends it.
        let promise = window().fetch_with_str_and_init(&url, &init);
        wasm_bindgen_futures::spawn_local(async move {
            let _ = JsFuture::from(promise).await;
        });
        true
    }
}

fn js_error(value: JsValue) -> NetError {
    NetError(value.as_string().unwrap_or_else(|| format!("{value:?}")))
}

/// A request with the session cookie: a POST of a JSON body, or a GET.
fn request_init(body: Option<&str>) -> Result<RequestInit, JsValue> {
    let init = RequestInit::new();
    init.set_credentials(RequestCredentials::SameOrigin);
    init.set_cache(RequestCache::NoStore);
    if let Some(body) = body {
        init.set_method("POST");
        let headers = web_sys::Headers::new()?;
        headers.set("Content-Type", "application/json")?;
        init.set_headers(&headers);
        init.set_body(&JsValue::from_str(body));
    } else {
        init.set_method("GET");
    }
    Ok(init)
}

async fn fetch(url: &str, body: Option<String>) -> Result<Reply, NetError> {
    let init = request_init(body.as_deref()).map_err(js_error)?;
    let answer = JsFuture::from(window().fetch_with_str_and_init(url, &init))
        .await
        .map_err(js_error)?;
    let answer: web_sys::Response = answer.dyn_into().map_err(js_error)?;
    let status = answer.status();
    let retry_after_s = answer
        .headers()
        .get("Retry-After")
        .ok()
        .flatten()
        .and_then(|v| v.trim().parse().ok());
    let text = JsFuture::from(answer.text().map_err(js_error)?)
        .await
        .map_err(js_error)?;
    Ok(Reply {
        status,
        body: text.as_string().unwrap_or_default(),
        retry_after_s,
    })
}

/// The elements the game owns inside `#game`.
struct Dom {
    document: Document,
    root: HtmlElement,
    canvas: HtmlCanvasElement,
    start: HtmlButtonElement,
    ready: HtmlButtonElement,
    score: HtmlElement,
    text: HtmlElement,
    keys: HtmlElement,
    problem: HtmlElement,
    next: HtmlElement,
    /// The survey link's words, for when it appears.
    to_survey: String,
}

fn element<T: JsCast>(document: &Document, tag: &str) -> Result<T, JsValue> {
    document
        .create_element(tag)?
        .dyn_into::<T>()
        .map_err(|_| JsValue::from_str(tag))
}

impl Dom {
    fn build(document: Document, root: HtmlElement, strings: &Strings) -> Result<Dom, JsValue> {
        let stage = element::<HtmlElement>(&document, "div")?;
        stage.set_class_name("sophie-stage");
        let canvas = element::<HtmlCanvasElement>(&document, "canvas")?;
        canvas.set_id("scene");
        canvas.set_width(scene::WIDTH as u32);
        canvas.set_height(scene::HEIGHT as u32);
        // The picture is described in words by #scene-text; the kitchen
        // takes the keys of #keyboard-help while it has the focus.
        canvas.set_tab_index(0);
        canvas.set_attribute("role", "application")?;
        canvas.set_attribute("aria-label", strings.get("game-canvas-label"))?;
        canvas.set_attribute("aria-describedby", "keyboard-help scene-text")?;
        stage.append_child(&canvas)?;

        let controls = element::<HtmlElement>(&document, "div")?;
        controls.set_class_name("sophie-controls");
        let start = element::<HtmlButtonElement>(&document, "button")?;
        start.set_id("start-button");
        start.set_type("button");
        start.set_text_content(Some(strings.get("game-start")));
        let ready = element::<HtmlButtonElement>(&document, "button")?;
        ready.set_id("ready-button");
        ready.set_type("button");
        ready.set_text_content(Some(strings.get("game-ready")));
        let score = element::<HtmlElement>(&document, "p")?;
        score.set_id("score");
        score.set_class_name("sophie-score");
        score.set_attribute("aria-live", "polite")?;
        controls.append_child(&start)?;
        controls.append_child(&ready)?;
        controls.append_child(&score)?;

        let text = element::<HtmlElement>(&document, "p")?;
        text.set_id("scene-text");
        text.set_class_name("sophie-scene-text");
        text.set_attribute("aria-live", "polite")?;
        let problem = element::<HtmlElement>(&document, "p")?;
        problem.set_id("game-problem");
        problem.set_attribute("role", "alert")?;
        problem.set_hidden(true);
        let next = element::<HtmlElement>(&document, "p")?;
        next.set_class_name("sophie-next");
        let keys = element::<HtmlElement>(&document, "p")?;
        keys.set_id("keyboard-help");
        keys.set_class_name("sophie-keys");

        root.append_child(&stage)?;
        root.append_child(&controls)?;
        root.append_child(&text)?;
        root.append_child(&keys)?;
        root.append_child(&problem)?;
        root.append_child(&next)?;
        Ok(Dom {
            document,
            root,
            canvas,
            start,
            ready,
            score,
            text,
            keys,
            problem,
            next,
            to_survey: strings.get("game-to-survey").to_owned(),
        })
    }

    fn set_button(&self, button: &HtmlButtonElement, state: Button) {
        button.set_hidden(state == Button::Hidden);
        button.set_disabled(state != Button::Enabled);
    }

    /// Brings the page in line with the game, touching only what changed.
    fn apply(&self, ui: &Ui, last: Option<&Ui>) -> Result<(), JsValue> {
        // Ready first: the focus can move from Start only to an enabled Ready.
        if last.map(|l| l.ready) != Some(ui.ready) {
            self.set_button(&self.ready, ui.ready);
        }
        if last.map(|l| l.start) != Some(ui.start) {
            let had_focus = self.document.active_element().is_some_and(|e| e == **self.start);
            self.set_button(&self.start, ui.start);
            if had_focus && ui.start == Button::Hidden {
                self.ready.focus()?;
            }
        }
        if last.map(|l| &l.score) != Some(&ui.score) {
            self.score.set_text_content(ui.score.as_deref());
        }
        if last.map(|l| &l.description) != Some(&ui.description) {
            self.text.set_text_content(Some(&ui.description));
        }
        if last.map(|l| &l.keys) != Some(&ui.keys) {
            self.keys.set_text_content(Some(&ui.keys));
        }
        if last.map(|l| &l.problem) != Some(&ui.problem) {
            self.problem.set_hidden(ui.problem.is_none());
            self.problem.set_text_content(ui.problem.as_deref());
        }
        if ui.survey && !last.is_some_and(|l| l.survey) {
            // The link exists only once the server has the whole log.
            let link = element::<HtmlAnchorElement>(&self.document, "a")?;
            link.set_id("to-survey");
            link.set_href(&format!("{}/survey", base_of(&self.root)));
            link.set_text_content(Some(&self.to_survey));
            self.next.append_child(&link)?;
            self.root.class_list().add_1("sophie-done")?;
        }
        Ok(())
    }
}

fn css(c: Rgba) -> String {
    format!("rgba({},{},{},{:.3})", c.0, c.1, c.2, c.3)
}

/// Paints a display list.
fn paint(
    ctx: &CanvasRenderingContext2d,
    cmds: &[Cmd],
    dash: &JsValue,
    solid: &JsValue,
) -> Result<(), JsValue> {
    for cmd in cmds {
        match cmd {
            Cmd::Fill(r, c) => {
                ctx.set_fill_style_str(&css(*c));
                ctx.fill_rect(r.x, r.y, r.w, r.h);
            }
            Cmd::Stroke(r, c, width) => {
                ctx.set_stroke_style_str(&css(*c));
                ctx.set_line_width(*width);
                ctx.stroke_rect(r.x, r.y, r.w, r.h);
            }
            Cmd::Disc { x, y, r, colour } => {
                ctx.set_fill_style_str(&css(*colour));
                ctx.begin_path();
                ctx.arc(*x, *y, *r, 0.0, std::f64::consts::TAU)?;
                ctx.fill();
            }
            Cmd::Circle {
                x,
                y,
                r,
                colour,
                width,
            } => {
                ctx.set_stroke_style_str(&css(*colour));
                ctx.set_line_width(*width);
                ctx.begin_path();
                ctx.arc(*x, *y, *r, 0.0, std::f64::consts::TAU)?;
                ctx.stroke();
            }
            Cmd::Line {
                from,
                to,
                colour,
                width,
                dashed,
            } => {
                ctx.set_stroke_style_str(&css(*colour));
                ctx.set_line_width(*width);
                if *dashed {
                    ctx.set_line_dash(dash)?;
                }
                ctx.begin_path();
                ctx.move_to(from.0, from.1);
                ctx.line_to(to.0, to.1);
                ctx.stroke();
                if *dashed {
                    ctx.set_line_dash(solid)?;
                }
            }
            Cmd::Triangle(points, c) => {
                ctx.set_fill_style_str(&css(*c));
                ctx.begin_path();
                ctx.move_to(points[0].0, points[0].1);
                ctx.line_to(points[1].0, points[1].1);
                ctx.line_to(points[2].0, points[2].1);
                ctx.close_path();
                ctx.fill();
            }
            Cmd::Text {
                x,
                y,
                text,
                size,
                colour,
                align,
                bold,
            } => {
                ctx.set_fill_style_str(&css(*colour));
                let weight = if *bold { "bold " } else { "" };
                ctx.set_font(&format!("{weight}{size}px system-ui, sans-serif"));
                ctx.set_text_align(match align {
                    Align::Left => "left",
                    Align::Centre => "center",
                    Align::Right => "right",
                });
                ctx.fill_text(text, *x, *y)?;
            }
        }
    }
    Ok(())
}

/// Frame timings, for the debug view and the benchmarks.
#[derive(Default)]
struct FrameStats {
    frames: u64,
    total_ms: f64,
    max_ms: f64,
    first_frame_ms: Option<f64>,
    ready_ms: Option<f64>,
}

struct App {
    game: Game<WebClock, WebStorage, WebNetwork>,
    queue: Queue,
    dom: Dom,
    ctx: CanvasRenderingContext2d,
    perf: Performance,
    cmds: Vec<Cmd>,
    last_ui: Option<Ui>,
    stats: FrameStats,
    dash: JsValue,
    solid: JsValue,
    pixel_ratio: f64,
}

impl App {
    /// One animation frame: queued input in, fixed updates, paint, page.
    fn frame(&mut self) -> Result<(), JsValue> {
        let begin = self.perf.now();
        let inputs: Vec<Input> = self.queue.borrow_mut().drain(..).collect();
        for input in inputs {
            self.game.push(input);
        }
        self.game.frame();
        self.game.draw(&mut self.cmds);
        let ratio = self.pixel_ratio;
        self.ctx.set_transform(ratio, 0.0, 0.0, ratio, 0.0, 0.0)?;
        paint(&self.ctx, &self.cmds, &self.dash, &self.solid)?;
        let ui = self.game.ui();
        if self.last_ui.as_ref() != Some(&ui) {
            self.dom.apply(&ui, self.last_ui.as_ref())?;
            self.last_ui = Some(ui);
        }
        let end = self.perf.now();
        let stats = &mut self.stats;
        stats.frames += 1;
        stats.total_ms += end - begin;
        stats.max_ms = stats.max_ms.max(end - begin);
        stats.first_frame_ms.get_or_insert(end);
        if stats.ready_ms.is_none() && self.game.stage() != GameStage::Loading {
            stats.ready_ms = Some(end);
            let w = window();
            js_sys::Reflect::set(
                &w,
                &"sophieFirstFrameMs".into(),
                &JsValue::from_f64(stats.first_frame_ms.unwrap_or(end)),
            )?;
            js_sys::Reflect::set(&w, &"sophieReady".into(), &JsValue::TRUE)?;
        }
        Ok(())
    }

    /// Canvas coordinates (800x600) of a pointer event, whatever the
    /// canvas's size on screen.
    fn point(canvas: &HtmlCanvasElement, event: &PointerEvent) -> (f64, f64) {
        let rect = canvas.get_bounding_client_rect();
        let scale = |logical: f64, shown: f64| if shown > 0.0 { logical / shown } else { 1.0 };
        (
            (f64::from(event.client_x()) - rect.left()) * scale(scene::WIDTH, rect.width()),
            (f64::from(event.client_y()) - rect.top()) * scale(scene::HEIGHT, rect.height()),
        )
    }
}

/// The handle JavaScript keeps: read-only views of the game for tests.
#[wasm_bindgen]
pub struct Client {
    app: Rc<RefCell<App>>,
}

#[wasm_bindgen]
impl Client {
    /// The game's state as JSON (`window.sophie.state`).
    pub fn debug_json(&self) -> String {
        let app = self.app.borrow();
        let mut value = app.game.debug();
        let s = &app.stats;
        value["perf"] = json!({
            "frames": s.frames,
            "mean_frame_ms": if s.frames > 0 { s.total_ms / s.frames as f64 } else { 0.0 },
            "max_frame_ms": s.max_ms,
            "first_frame_ms": s.first_frame_ms,
            "ready_ms": s.ready_ms,
        });
        value.to_string()
    }
}

fn listen<E: wasm_bindgen::convert::FromWasmAbi + 'static>(
    target: &web_sys::EventTarget,
    kind: &str,
    handler: impl FnMut(E) + 'static,
) -> Result<(), JsValue> {
    let closure = Closure::<dyn FnMut(E)>::new(handler);
    target.add_event_listener_with_callback(kind, closure.as_ref().unchecked_ref())?;
    // The listeners live as long as the page.
    closure.forget();
    Ok(())
}

/// Queues the input a DOM event means, for the next frame.
fn queue_on<E: wasm_bindgen::convert::FromWasmAbi + 'static>(
    target: &web_sys::EventTarget,
    kind: &str,
    queue: &Queue,
    input: impl Fn(&E) -> Input + 'static,
) -> Result<(), JsValue> {
    let queue = queue.clone();
    listen(target, kind, move |e: E| queue.borrow_mut().push_back(input(&e)))
}

/// The study's path prefix behind a reverse proxy (`data-base` of #game,
/// `/kitchen`), which every URL of the client starts with; `""` without one.
fn base_of(root: &HtmlElement) -> String {
    root.get_attribute("data-base").unwrap_or_default()
}

/// Calls `frame` with the frame's timestamp on every animation frame, from
/// the next one on, for as long as the page lives.
fn every_frame(mut frame: impl FnMut(f64) + 'static) -> Result<(), JsValue> {
    let tick: FrameCallback = Rc::default();
    let again = tick.clone();
    *tick.borrow_mut() = Some(Closure::new(move |now: f64| {
        frame(now);
        if let Some(f) = again.borrow().as_ref() {
            let _ = window().request_animation_frame(f.as_ref().unchecked_ref());
        }
    }));
    let first = tick.borrow();
    window().request_animation_frame(first.as_ref().expect("set above").as_ref().unchecked_ref())?;
    Ok(())
}

/// Starts the game inside `root` (the page's `#game`).
#[wasm_bindgen]
pub fn start(root: HtmlElement) -> Result<Client, JsValue> {
    let w = window();
    let document = w.document().ok_or("no document")?;
    let page = PageData::parse(
        root.get_attribute("data-session-id"),
        root.get_attribute("data-condition"),
        root.get_attribute("data-variant"),
        root.get_attribute("data-config"),
        root.get_attribute("data-strings"),
    )
    .map_err(|e| JsValue::from_str(&e.0))?;
    let perf = w.performance().ok_or("no performance clock")?;
    let queue: Queue = Rc::default();
    let network = WebNetwork {
        session_url: format!(
            "{}/api/sessions/{}",
            base_of(&root),
            js_sys::encode_uri_component(&page.session_id)
        ),
        queue: queue.clone(),
    };
    let storage = WebStorage(w.local_storage().ok().flatten());
    let mut game = Game::new(page, WebClock(perf.clone()), storage, network);
    game.set_touch(
        w.match_media("(pointer: coarse)")
            .ok()
            .flatten()
            .is_some_and(|m| m.matches()),
    );

    let dom = Dom::build(document.clone(), root, game.strings())?;
    let pixel_ratio = w.device_pixel_ratio().clamp(1.0, 3.0);
    dom.canvas.set_width((scene::WIDTH * pixel_ratio) as u32);
    dom.canvas.set_height((scene::HEIGHT * pixel_ratio) as u32);
    let ctx = dom
        .canvas
        .get_context("2d")?
        .ok_or("no 2d canvas")?
        .dyn_into::<CanvasRenderingContext2d>()?;
    let dash = js_sys::Array::of2(&JsValue::from_f64(8.0), &JsValue::from_f64(6.0)).into();
    let solid = js_sys::Array::new().into();

    let canvas = dom.canvas.clone();
    let start_button = dom.start.clone();
    let ready_button = dom.ready.clone();
    let app = Rc::new(RefCell::new(App {
        game,
        queue: queue.clone(),
        dom,
        ctx,
        perf,
        cmds: Vec::with_capacity(256),
        last_ui: None,
        stats: FrameStats::default(),
        dash,
        solid,
        pixel_ratio,
    }));

    // DOM events only queue input; the next frame drains it.
    {
        let c = canvas.clone();
        queue_on(&canvas, "pointerdown", &queue, move |e: &PointerEvent| {
            e.prevent_default();
            let _ = c.set_pointer_capture(e.pointer_id());
            let (x, y) = App::point(&c, e);
            Input::PointerDown {
                x,
                y,
                button: e.button(),
                alt: e.alt_key(),
                touch: e.pointer_type() == "touch",
            }
        })?;
        let c = canvas.clone();
        queue_on(&canvas, "pointermove", &queue, move |e: &PointerEvent| {
            let (x, y) = App::point(&c, e);
            Input::PointerMove { x, y }
        })?;
        let c = canvas.clone();
        queue_on(&canvas, "pointerup", &queue, move |e: &PointerEvent| {
            let (x, y) = App::point(&c, e);
            Input::PointerUp { x, y }
        })?;
        queue_on(&canvas, "pointercancel", &queue, |_: &PointerEvent| {
            Input::PointerCancel
        })?;
        queue_on(&canvas, "pointerleave", &queue, |_: &PointerEvent| {
            Input::PointerLeave
        })?;
        // The keys of `teach::Key` while the kitchen has the focus; the
        // arrows then move no page.
        let keys = queue.clone();
        listen(&canvas, "keydown", move |e: web_sys::KeyboardEvent| {
            if e.ctrl_key() || e.meta_key() || e.alt_key() {
                return;
            }
            if let Some(key) = Key::from_dom(&e.key(), e.shift_key()) {
                e.prevent_default();
                keys.borrow_mut().push_back(Input::Key(key));
            }
        })?;
        // Right-click (and a long press) is guidance, never the browser's menu.
        listen(&canvas, "contextmenu", move |e: web_sys::Event| {
            e.prevent_default()
        })?;
        queue_on(&start_button, "click", &queue, |_: &web_sys::Event| Input::Start)?;
        queue_on(&ready_button, "click", &queue, |_: &web_sys::Event| Input::Ready)?;
    }

    // The page going away is handled at once: no frame will follow.
    let hide = {
        let app = app.clone();
        Rc::new(move || {
            if let Ok(mut app) = app.try_borrow_mut() {
                app.queue.borrow_mut().push_back(Input::PageHidden);
                let _ = app.frame();
            }
        })
    };
    {
        let on_hide = hide.clone();
        listen(&w, "pagehide", move |_: web_sys::Event| on_hide())?;
        let doc = document.clone();
        listen(&document, "visibilitychange", move |_: web_sys::Event| {
            if doc.visibility_state() == web_sys::VisibilityState::Hidden {
                hide();
            }
        })?;
    }

    // The first frame is drawn now, not a frame later.
    app.borrow_mut().frame()?;
    let looped = app.clone();
    every_frame(move |_| {
        if let Err(e) = looped.borrow_mut().frame() {
            web_sys::console::error_2(&"sophie: frame failed".into(), &e);
        }
    })?;
    Ok(Client { app })
}

/// The researcher's viewer (`start_viewer`), only in the viewer's build
/// (`--features viewer`, `static/pkg-viewer/`): the participant's download
/// carries none of it.
#[cfg(feature = "viewer")]
mod researcher {
    use super::*;
    use crate::viewer::Viewer;

    /// The researcher's viewer in the page: its canvas and its frame loop.
    struct ViewerApp {
        viewer: Viewer,
        ctx: CanvasRenderingContext2d,
        cmds: Vec<Cmd>,
        dash: JsValue,
        solid: JsValue,
        pixel_ratio: f64,
        last_frame: Option<f64>,
    }

    impl ViewerApp {
        fn paint(&mut self) -> Result<(), JsValue> {
            self.viewer.draw(&mut self.cmds);
            let ratio = self.pixel_ratio;
            self.ctx.set_transform(ratio, 0.0, 0.0, ratio, 0.0, 0.0)?;
            paint(&self.ctx, &self.cmds, &self.dash, &self.solid)
        }

        /// One animation frame at `now` (the frame's timestamp, ms).
        fn frame(&mut self, now: f64) -> Result<(), JsValue> {
            let elapsed = self.last_frame.map_or(0.0, |last| (now - last).max(0.0));
            self.last_frame = Some(now);
            self.viewer.advance(elapsed);
            self.paint()
        }
    }

    /// The handle `static/viewer.js` keeps: the viewer's controls and views.
    /// It takes no input on the canvas and sends nothing to the server.
    #[wasm_bindgen(js_name = Viewer)]
    pub struct ViewerHandle {
        app: Rc<RefCell<ViewerApp>>,
    }

    #[wasm_bindgen(js_class = Viewer)]
    impl ViewerHandle {
        /// Loads (or reloads) the session's log: the JSON of `/admin/api/sessions/{id}/log`.
        pub fn load(&self, log_json: &str) -> Result<(), JsValue> {
            let mut app = self.app.borrow_mut();
            let result = app.viewer.load(log_json);
            app.paint()?;
            result.map_err(|e| JsValue::from_str(&e))
        }

        /// Appends a live `batch`: `"appended"`, `"stale"` (held already) or
        /// `"reload"` (it begins after the events held: load the log again).
        pub fn append(&self, batch_json: &str) -> Result<String, JsValue> {
            self.app
                .borrow_mut()
                .viewer
                .append(batch_json)
                .map(|a| a.name().to_owned())
                .map_err(|e| JsValue::from_str(&e))
        }

        pub fn play(&self) {
            self.app.borrow_mut().viewer.play();
        }

        pub fn pause(&self) {
            self.app.borrow_mut().viewer.pause();
        }

        pub fn set_speed(&self, speed: f64) {
            self.app.borrow_mut().viewer.set_speed(speed);
        }

        pub fn step_by(&self, n: i32) {
            self.app.borrow_mut().viewer.step_by(i64::from(n));
        }

        pub fn seek_index(&self, index: u32) {
            self.app.borrow_mut().viewer.seek_index(index as usize);
        }

        /// The moment right after the k-th action; false if there is none.
        pub fn seek_step(&self, k: u32) -> bool {
            self.app.borrow_mut().viewer.seek_step(k)
        }

        pub fn seek_trial(&self, n: u32) -> bool {
            self.app.borrow_mut().viewer.seek_trial(n)
        }

        /// The last event at or before `t_ms` (the timeline's clicks).
        pub fn seek_time(&self, t_ms: f64) {
            self.app.borrow_mut().viewer.seek_time(t_ms);
        }

        pub fn go_live(&self) {
            self.app.borrow_mut().viewer.go_live();
        }

        pub fn cursor(&self) -> u32 {
            self.app.borrow().viewer.cursor() as u32
        }

        /// How many events the viewer holds.
        pub fn events_count(&self) -> u32 {
            self.app.borrow().viewer.events().len() as u32
        }

        /// The `t_ms` of the moment right after the k-th action, if there is one.
        pub fn t_ms_of_step(&self, k: u32) -> Option<f64> {
            let app = self.app.borrow();
            let index = app.viewer.mind().index_of_step(k)?;
            app.viewer.events().get(index).map(|e| e.t_ms as f64)
        }

        /// Cursor, events, step, trial, playing, speed, live and the current `Moment`.
        pub fn state_json(&self) -> String {
            self.app.borrow().viewer.state().to_string()
        }

        /// The timeline's marks.
        pub fn timeline_json(&self) -> String {
            // Through `Value`, as `state_json`: one serialiser of these types in the build.
            serde_json::to_value(self.app.borrow().viewer.mind().marks())
                .map_or_else(|_| "[]".into(), |v| v.to_string())
        }

        /// The `Moment` after event `index`, or `null`.
        pub fn moment_json(&self, index: u32) -> String {
            let app = self.app.borrow();
            let moment = app.viewer.mind().moments().get(index as usize);
            serde_json::to_value(moment).map_or_else(|_| "null".into(), |v| v.to_string())
        }
    }

    /// Starts the researcher's viewer in `root` (the admin page's `#viewer`):
    /// a canvas of its own and a `requestAnimationFrame` loop. The log comes
    /// through the handle's `load` and `append`.
    #[wasm_bindgen]
    pub fn start_viewer(root: HtmlElement) -> Result<ViewerHandle, JsValue> {
        let w = window();
        let document = w.document().ok_or("no document")?;
        let stage = element::<HtmlElement>(&document, "div")?;
        stage.set_class_name("viewer-stage");
        let canvas = element::<HtmlCanvasElement>(&document, "canvas")?;
        canvas.set_id("viewer-scene");
        canvas.set_class_name("viewer-canvas");
        canvas.set_attribute("role", "img")?;
        canvas.set_attribute("aria-label", "Sophie's kitchen as the participant saw it")?;
        let pixel_ratio = w.device_pixel_ratio().clamp(1.0, 3.0);
        canvas.set_width((scene::WIDTH * pixel_ratio) as u32);
        canvas.set_height((scene::HEIGHT * pixel_ratio) as u32);
        stage.append_child(&canvas)?;
        root.append_child(&stage)?;
        let ctx = canvas
            .get_context("2d")?
            .ok_or("no 2d canvas")?
            .dyn_into::<CanvasRenderingContext2d>()?;
        // The picture's words as the participant saw them (`data-strings`
        // of `#viewer`, as `/play` gives them); without them each shows its id.
        let strings = root
            .get_attribute("data-strings")
            .map(|json| Strings::from_json(&json))
            .transpose()
            .map_err(|e| JsValue::from_str(&e))?
            .unwrap_or_default();
        let app = Rc::new(RefCell::new(ViewerApp {
            viewer: Viewer::new(strings),
            ctx,
            cmds: Vec::with_capacity(256),
            dash: js_sys::Array::of2(&JsValue::from_f64(8.0), &JsValue::from_f64(6.0)).into(),
            solid: js_sys::Array::new().into(),
            pixel_ratio,
            last_frame: None,
        }));
        app.borrow_mut().paint()?;
        let looped = app.clone();
        every_frame(move |now| {
            if let Ok(mut app) = looped.try_borrow_mut()
                && let Err(e) = app.frame(now)
            {
                web_sys::console::error_2(&"sophie viewer: frame failed".into(), &e);
            }
        })?;
        Ok(ViewerHandle { app })
    }
}
