//! The whole game, natively: a manual clock, an in-memory store and a fake
//! server that checks every batch as the real one does (numbering,
//! duplicates, replay). Each test plays part of a session by pushing the
//! inputs the browser would push.

use serde_json::{Value, json};
use shared::api::{BatchAccepted, SessionView, parse_batch};
use shared::replay::Replay;
use shared::{Condition, Event, EventKind, Object, SessionConfig, Variant, World};
use sophie_client::game::{Button, Game, GameStage, Input};
use sophie_client::ports::{
    ManualClock, MemoryStorage, NetError, RecordingNetwork, Reply, Request, Response, Storage,
};
use sophie_client::scene::Cmd;
use sophie_client::session::{GameConfig, PageData};
use sophie_client::strings;
use sophie_client::teach::{self, Key};

// The shipped catalogues, read as the server reads them.
#[path = "../src/ftl.rs"]
mod ftl;

/// The server's side of the events API, as `docs/api.md` describes it.
struct FakeServer {
    condition: Condition,
    world: &'static World,
    bodies: Vec<String>,
    events: Vec<Event>,
    seen: Vec<Option<bool>>,
    replay: Replay<'static>,
    online: bool,
    /// Answers every batch with 503, as a server whose disk is full.
    unavailable: bool,
    duplicates: usize,
}

/// An answer of the fake server.
fn reply(status: u16, body: impl ToString) -> Result<Reply, NetError> {
    Ok(Reply {
        status,
        body: body.to_string(),
        retry_after_s: None,
    })
}

impl FakeServer {
    /// Replays every batch with the session's own agent, as the real
    /// server does: each choice the game logs must be the agent's.
    fn new(condition: Condition, variant: Variant, config: &GameConfig) -> Self {
        let world = World::get(variant);
        Self {
            condition,
            world,
            bodies: Vec::new(),
            events: Vec::new(),
            seen: Vec::new(),
            replay: Replay::verifying(world, condition, config),
            online: true,
            unavailable: false,
            duplicates: 0,
        }
    }

    fn handle(&mut self, request: &Request) -> Result<Reply, NetError> {
        if !self.online {
            return Err(NetError("offline".into()));
        }
        match request {
            Request::GetSession => {
                // The server adds fields of its own to every event.
                let events: Vec<Value> = self
                    .events
                    .iter()
                    .map(|e| {
                        let mut v = serde_json::to_value(e).unwrap();
                        v["received_at"] = json!("2026-12-15T00:00:00Z");
                        v["state"] = json!("agent=shelf");
                        v
                    })
                    .collect();
                let view = SessionView {
                    session_id: "s1".into(),
                    condition: self.condition.name().into(),
                    variant: "online".into(),
                    stage: self.replay.stage().into(),
                    next_seq: self.bodies.len() as u64,
                    events,
                    config: SessionConfig::default(),
                };
                reply(200, serde_json::to_value(view).unwrap())
            }
            Request::PostEvents { seq, body } => self.post(*seq, body),
        }
    }

    /// How many stored events are of a kind.
    fn count(&self, kind: impl Fn(&EventKind) -> bool) -> usize {
        self.events.iter().filter(|e| kind(&e.kind)).count()
    }

    fn post(&mut self, seq: u64, body: &str) -> Result<Reply, NetError> {
        if self.unavailable {
            return reply(
                503,
                json!({"error": "unavailable", "message": "the study's database is full"}),
            );
        }
        // The server's own parser reads the body.
        let batch = parse_batch(body.as_bytes()).expect("a well-formed batch");
        assert_eq!(batch.seq, seq, "the body carries its own number");
        let seq = seq as usize;
        let stage = self.replay.stage();
        let ok = |duplicate, next_seq: usize| {
            let accepted = BatchAccepted {
                accepted: 1,
                duplicate,
                next_seq: next_seq as u64,
                stage: stage.into(),
            };
            reply(200, serde_json::to_value(accepted).unwrap())
        };
        if seq < self.bodies.len() {
            if self.bodies[seq] == body {
                self.duplicates += 1;
                return ok(true, self.bodies.len());
            }
            return reply(409, "conflict");
        }
        if seq > self.bodies.len() {
            return reply(409, "gap");
        }
        let events = batch.events;
        match self.replay.check_batch(&events) {
            Ok(replayed) => {
                self.seen.extend(replayed.iter().map(|r| r.seen));
                self.events.extend(events);
                self.bodies.push(body.to_owned());
                ok(false, self.bodies.len())
            }
            Err(e) => reply(422, e),
        }
    }
}

struct Harness {
    game: Game<ManualClock, MemoryStorage, RecordingNetwork>,
    clock: ManualClock,
    net: RecordingNetwork,
    storage: MemoryStorage,
    server: FakeServer,
    page: PageData,
}

fn page(condition: Condition, object_rewards: bool) -> PageData {
    PageData {
        session_id: "s1".into(),
        condition,
        variant: Variant::Online,
        config: GameConfig {
            seed: 42,
            object_rewards,
            ..GameConfig::default()
        },
        strings: ftl::english(),
    }
}

impl Harness {
    fn new(condition: Condition) -> Self {
        Self::with_page(page(condition, false))
    }

    /// A new game whose training has begun.
    fn started(condition: Condition) -> Self {
        let mut h = Self::new(condition);
        h.start();
        h
    }

    fn with_page(page: PageData) -> Self {
        let server = FakeServer::new(page.condition, page.variant, &page.config);
        let storage = MemoryStorage::new();
        Self::boot(page, storage, server)
    }

    fn boot(page: PageData, storage: MemoryStorage, server: FakeServer) -> Self {
        let clock = ManualClock::new();
        let net = RecordingNetwork::new();
        let game = Game::new(page.clone(), clock.clone(), storage.clone(), net.clone());
        let mut h = Harness {
            game,
            clock,
            net,
            storage,
            server,
            page,
        };
        h.run_until(|g| g.stage() != GameStage::Loading, 5_000);
        h
    }

    /// The page is reloaded: a new game on the same storage and server.
    fn reload(self) -> Self {
        Self::boot(self.page, self.storage, self.server)
    }

    /// One animation frame of 1/60 s, answering the requests of the last one.
    fn frame(&mut self) {
        for request in self.net.take() {
            let result = self.server.handle(&request);
            self.game.push(Input::Response(Response {
                to: request.kind(),
                result,
            }));
        }
        self.clock.advance(1000.0 / 60.0);
        self.game.frame();
    }

    fn run(&mut self, ms: f64) {
        let end = self.game.time_ms() + ms;
        while self.game.time_ms() < end {
            self.frame();
        }
    }

    fn run_until(
        &mut self,
        mut done: impl FnMut(&Game<ManualClock, MemoryStorage, RecordingNetwork>) -> bool,
        max_ms: u32,
    ) {
        let max_ms = f64::from(max_ms);
        let end = self.clock_ms() + max_ms;
        while !done(&self.game) {
            assert!(
                self.clock_ms() < end,
                "not reached within {max_ms} ms: {}",
                self.game.debug()
            );
            self.frame();
        }
    }

    fn clock_ms(&self) -> f64 {
        use sophie_client::ports::Clock;
        self.clock.now_ms()
    }

    fn push(&mut self, input: Input) {
        self.game.push(input);
    }

    fn press(&mut self, x: f64, y: f64, button: i16, alt: bool) {
        self.push(Input::PointerDown {
            x,
            y,
            button,
            alt,
            touch: false,
        });
    }

    fn drag(&mut self, x: f64, y: f64, dy: f64) {
        self.press(x, y, 0, false);
        self.frame();
        self.push(Input::PointerMove { x, y: y + dy / 2.0 });
        self.frame();
        self.push(Input::PointerUp { x, y: y + dy });
        self.frame();
    }

    fn right_click(&mut self, object: Object) {
        let (x, y) = self.centre_of(object);
        self.press(x, y, 2, false);
        self.push(Input::PointerUp { x, y });
        self.frame();
    }

    fn debug(&self) -> Value {
        self.game.debug()
    }

    /// A count of the game's debug view.
    fn debug_count(&self, key: &str) -> u64 {
        self.debug()[key].as_u64().unwrap()
    }

    fn centre_of(&self, object: Object) -> (f64, f64) {
        let debug = self.debug();
        let o = debug["objects"]
            .as_array()
            .unwrap()
            .iter()
            .find(|o| o["name"] == object.name())
            .unwrap()
            .clone();
        (
            o["x"].as_f64().unwrap() + o["w"].as_f64().unwrap() / 2.0,
            o["y"].as_f64().unwrap() + o["h"].as_f64().unwrap() / 2.0,
        )
    }

    fn start(&mut self) {
        self.push(Input::Start);
        self.frame();
        assert_eq!(self.game.stage(), GameStage::Training);
    }

    fn finish(&mut self) {
        self.push(Input::Ready);
        self.frame();
        self.run_until(|g| g.stage() == GameStage::Finished && g.ui().survey, 200_000);
    }

    fn actions(&self) -> usize {
        self.server.count(|k| matches!(k, EventKind::Action { .. }))
    }

    fn rewards(&self) -> usize {
        self.server.count(|k| matches!(k, EventKind::Reward { .. }))
    }

    /// The server takes batches again: everything buffered reaches it
    /// within `max_ms`, the test ends and the whole log is there, once.
    fn deliver_and_finish(&mut self, max_ms: u32) {
        self.run_until(|g| g.outbox().all_acknowledged(), max_ms);
        self.finish();
        assert_complete(&self.server);
    }
}

/// The log checks of the issue: steps contiguous, time never back, no
/// event twice, and the whole log replays.
fn assert_complete(server: &FakeServer) {
    let (replay, _) = Replay::log(server.world, server.condition, &server.events).expect("the log replays");
    let mut actions = 0;
    let mut last_t = 0;
    for e in &server.events {
        assert_eq!(e.step, actions, "steps are contiguous: {e:?}");
        assert!(e.t_ms >= last_t, "time never goes back: {e:?}");
        last_t = e.t_ms;
        if matches!(e.kind, EventKind::Action { .. }) {
            actions += 1;
        }
    }
    assert_eq!(server.count(|k| *k == EventKind::Start), 1, "one start");
    assert_eq!(replay.next_step(), actions);
}

#[test]
fn practice_messages_reach_no_agent_and_are_not_logged() {
    let mut h = Harness::new(Condition::Guidance);
    assert_eq!(h.game.stage(), GameStage::Practice);
    assert_eq!(h.game.ui().start, Button::Enabled);
    assert_eq!(h.game.ui().ready, Button::Disabled);
    h.drag(400.0, 400.0, -60.0);
    h.right_click(Object::Eggs);
    h.run(3000.0);
    let debug = h.debug();
    assert_eq!(debug["rewards"][0]["practice"], json!(true));
    assert_eq!(debug["guidance"][0]["practice"], json!(true));
    assert_eq!(debug["step"], json!(0), "Sophie does not act in practice");
    assert!(h.server.events.is_empty(), "nothing of the practice is logged");
    assert!(h.net.take().is_empty(), "nothing is sent");
}

#[test]
fn a_session_runs_from_start_to_the_score_and_its_log_replays() {
    let mut h = Harness::started(Condition::Baseline);
    h.run(20_000.0);
    h.finish();
    assert_complete(&h.server);
    let replay = Replay::log(h.server.world, h.server.condition, &h.server.events)
        .unwrap()
        .0;
    assert_eq!(replay.stage(), shared::LogStage::Tested);
    let last = h.server.events.last().unwrap();
    let EventKind::TestEnd { score, .. } = last.kind else {
        panic!("the log ends with test_end: {last:?}")
    };
    assert_eq!(h.debug()["score"], json!(score));
    assert!(h.game.ui().score.unwrap().contains(&score.to_string()));
    assert_eq!(h.game.ui().ready, Button::Hidden);
    let greedy = h
        .server
        .events
        .iter()
        .skip_while(|e| e.kind != EventKind::Ready)
        .filter(|e| matches!(e.kind, EventKind::Action { .. }))
        .all(|e| {
            matches!(
                e.kind,
                EventKind::Action {
                    chosen_by: shared::ChosenBy::Greedy,
                    ..
                }
            )
        });
    assert!(greedy, "test actions are greedy");
}

#[test]
fn feedback_drags_are_logged_with_their_sign_and_size() {
    let mut h = Harness::started(Condition::Baseline);
    h.run_until(|g| g.debug()["step"].as_u64().unwrap() >= 1, 10_000);
    h.drag(400.0, 420.0, -60.0);
    h.drag(400.0, 420.0, 200.0);
    h.run(2000.0);
    let rewards: Vec<(f64, u32)> = h
        .server
        .events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Reward { value, object } => {
                assert_eq!(object, None, "object rewards are off");
                Some((value.value(), e.step))
            }
            _ => None,
        })
        .collect();
    assert_eq!(rewards.iter().map(|r| r.0).collect::<Vec<_>>(), vec![0.5, -1.0]);
    assert!(
        rewards.iter().all(|r| r.1 >= 1),
        "they belong to an action's cycle"
    );
}

#[test]
fn a_click_without_a_drag_sends_nothing() {
    let mut h = Harness::started(Condition::Baseline);
    h.drag(400.0, 420.0, 0.0);
    h.run(1500.0);
    assert!(
        !h.server
            .events
            .iter()
            .any(|e| matches!(e.kind, EventKind::Reward { .. }))
    );
}

/// The first object of the debug view that Sophie does not see.
fn first_unseen(debug: &Value) -> Option<Object> {
    let objects = debug["objects"].as_array().unwrap();
    let object = objects.iter().find(|o| o["seen"] == json!(false))?;
    Some(object["name"].as_str().unwrap().parse().unwrap())
}

#[test]
fn guidance_is_seen_only_on_objects_sophie_faces_or_holds() {
    let mut h = Harness::started(Condition::Guidance);
    // At the start everything is on the shelf she faces.
    h.right_click(Object::Tray);
    // Wait until she stands somewhere else, with something left on the shelf.
    h.run_until(
        |g| {
            let d = g.debug();
            d["phase"] == "wait" && d["phase_left_ms"].as_f64().unwrap() > 200.0 && first_unseen(&d).is_some()
        },
        60_000,
    );
    let unseen = first_unseen(&h.debug()).unwrap();
    h.right_click(unseen);
    h.run(2500.0);
    let client: Vec<(String, bool)> = h.debug()["guidance"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            (
                g["object"].as_str().unwrap().to_owned(),
                g["seen"].as_bool().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        client,
        vec![("tray".to_owned(), true), (unseen.name().to_owned(), false)]
    );
    let server: Vec<(Object, bool)> = h
        .server
        .events
        .iter()
        .zip(&h.server.seen)
        .filter_map(|(e, seen)| match e.kind {
            EventKind::Guidance { object } => Some((object, seen.unwrap())),
            _ => None,
        })
        .collect();
    assert_eq!(
        server,
        vec![(Object::Tray, true), (unseen, false)],
        "replay agrees on what was seen"
    );
    assert_complete(&h.server);
}

#[test]
fn baseline_and_undo_have_no_guidance() {
    for condition in [Condition::Baseline, Condition::Undo] {
        let mut h = Harness::new(condition);
        h.right_click(Object::Flour);
        assert_eq!(h.debug()["marks"], json!(0), "{condition}: no square in practice");
        h.start();
        h.right_click(Object::Flour);
        // Alt-click is the same as a right click.
        let (x, y) = h.centre_of(Object::Eggs);
        h.press(x, y, 0, true);
        h.push(Input::PointerUp { x, y: y - 80.0 });
        h.frame();
        assert_eq!(h.debug()["marks"], json!(0), "{condition}");
        h.run(2000.0);
        assert!(
            !h.server
                .events
                .iter()
                .any(|e| matches!(e.kind, EventKind::Guidance { .. } | EventKind::Reward { .. })),
            "{condition}"
        );
    }
}

#[test]
fn alt_click_guides_like_the_right_button() {
    let mut h = Harness::started(Condition::GazeGuide);
    let (x, y) = h.centre_of(Object::Flour);
    h.press(x, y, 0, true);
    h.push(Input::PointerUp { x, y });
    h.frame();
    assert_eq!(h.debug()["marks"], json!(1));
    h.run(2000.0);
    assert!(h.server.events.iter().any(|e| e.kind
        == EventKind::Guidance {
            object: Object::Flour
        }));
}

#[test]
fn guidance_on_a_place_is_not_a_message() {
    let mut h = Harness::started(Condition::Guidance);
    h.press(400.0, 259.0, 2, false);
    h.frame();
    assert_eq!(h.debug()["marks"], json!(0));
}

#[test]
fn object_rewards_name_the_object_pressed_on() {
    let mut h = Harness::with_page(page(Condition::Baseline, true));
    h.start();
    let (x, y) = h.centre_of(Object::Eggs);
    h.drag(x, y, -120.0);
    h.drag(400.0, 520.0, 30.0);
    h.run(2000.0);
    let rewards: Vec<(f64, Option<Object>)> = h
        .server
        .events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Reward { value, object } => Some((value.value(), object)),
            _ => None,
        })
        .collect();
    assert_eq!(rewards, vec![(1.0, Some(Object::Eggs)), (-0.25, None)]);
}

#[test]
fn gaze_guide_gazes_at_each_object_it_considers_before_acting() {
    let mut h = Harness::started(Condition::GazeGuide);
    h.run_until(|g| g.debug()["step"].as_u64().unwrap() >= 6, 120_000);
    // Before each action: one gaze per object of attention of A*, a second apart.
    let world = World::get(Variant::Online);
    let mut agent = shared::Agent::new(world, Condition::GazeGuide, 42);
    let mut gazes: Vec<(Object, u64)> = Vec::new();
    for e in &h.server.events {
        match &e.kind {
            EventKind::Gaze { object, ms } => {
                assert_eq!(*ms, 1000);
                gazes.push((*object, e.t_ms));
            }
            EventKind::Action { .. } => {
                let expected = match agent.begin_phase() {
                    shared::PreActionPhase::Gaze(objects) => objects.to_vec(),
                    other => panic!("{other:?}"),
                };
                assert_eq!(gazes.iter().map(|g| g.0).collect::<Vec<_>>(), expected);
                for pair in gazes.windows(2) {
                    assert!(pair[1].1 - pair[0].1 >= 999, "{pair:?}");
                }
                if let Some(last) = gazes.last() {
                    assert!(e.t_ms - last.1 >= 999, "the last gaze lasts its second");
                }
                gazes.clear();
                agent.choose_now();
                agent.execute(e.choice().unwrap()).unwrap();
            }
            _ => {}
        }
    }
}

#[test]
fn the_agent_waits_for_the_reward_window_and_the_guidance_wait() {
    for (condition, least) in [(Condition::Baseline, 1800), (Condition::Guidance, 2300)] {
        let mut h = Harness::started(condition);
        h.run(30_000.0);
        let times: Vec<(u64, bool)> = {
            let mut v = Vec::new();
            let mut after_reset = false;
            for e in &h.server.events {
                match e.kind {
                    EventKind::TrialStart => after_reset = true,
                    EventKind::Action { .. } => {
                        v.push((e.t_ms, after_reset));
                        after_reset = false;
                    }
                    _ => {}
                }
            }
            v
        };
        assert!(times.len() > 5, "{condition}: {}", times.len());
        for pair in times.windows(2) {
            if !pair[1].1 {
                let gap = pair[1].0 - pair[0].0;
                assert!(gap + 17 >= least, "{condition}: actions {gap} ms apart");
            }
        }
    }
}

#[test]
fn a_network_cut_loses_nothing_and_duplicates_nothing() {
    let mut h = Harness::started(Condition::Guidance);
    h.run(5000.0);
    h.right_click(Object::Flour);
    h.drag(400.0, 420.0, -100.0);
    h.server.online = false;
    h.run(15_000.0);
    h.drag(400.0, 420.0, 100.0);
    assert!(h.debug_count("failures") >= 3, "{}", h.debug());
    assert!(h.debug_count("unacked_events") > 0);
    h.server.online = true;
    h.deliver_and_finish(20_000);
    assert_eq!(h.rewards(), 2, "both drags are stored, once each");
}

#[test]
fn a_server_that_cannot_store_keeps_the_buffer_through_a_reload_until_it_recovers() {
    let mut h = Harness::started(Condition::Guidance);
    h.run(3000.0);
    h.server.unavailable = true;
    h.drag(400.0, 420.0, -100.0);
    h.run(12_000.0);
    h.drag(400.0, 420.0, 100.0);
    h.run(1000.0);
    assert!(h.debug_count("failures") >= 3, "{}", h.debug());
    assert!(h.debug_count("unacked_events") > 0);
    // The participant reloads while the server still refuses: the buffer
    // comes back from storage.
    let mut h = h.reload();
    h.run(5000.0);
    assert!(h.debug_count("unacked_events") > 0);
    h.server.unavailable = false;
    h.deliver_and_finish(30_000);
    assert_eq!(h.rewards(), 2);
}

#[test]
fn an_answer_lost_on_the_way_back_is_resent_and_stored_once() {
    let mut h = Harness::started(Condition::Baseline);
    h.run(4000.0);
    // The server stores the next batch but the answer never arrives.
    h.run_until(|g| g.outbox().in_flight(), 5000);
    let requests = h.net.take();
    for r in &requests {
        let _ = h.server.handle(r);
    }
    h.deliver_and_finish(30_000);
    assert!(h.server.duplicates >= 1);
}

#[test]
fn a_reload_mid_training_resumes_from_the_log() {
    let mut h = Harness::started(Condition::Undo);
    h.run(6000.0);
    h.drag(400.0, 420.0, 120.0);
    // The last events have not reached the server when the page goes.
    h.server.online = false;
    h.run(3000.0);
    h.push(Input::PageHidden);
    h.frame();
    let step_before = h.debug_count("step");
    let local = h
        .storage
        .get("sophie-outbox-s1")
        .expect("unacknowledged events are stored");
    assert!(local.contains("\"reward\""), "{local}");
    h.server.online = true;
    let agent_before = h.game.agent().clone();
    let mut h = h.reload();
    assert_eq!(h.game.stage(), GameStage::Training);
    assert_eq!(h.debug_count("step"), step_before);
    let last_logged = h.server.events.last().unwrap().t_ms;
    assert!(
        h.game.time_ms() >= last_logged as f64,
        "time goes on from the last event"
    );
    // The rebuilt agent is the one that was lost.
    let world = World::get(Variant::Online);
    for s in world.state_ids() {
        for e in world.edges(s) {
            assert_eq!(h.game.agent().q(s, e.action), agent_before.q(s, e.action));
        }
    }
    h.run(8000.0);
    h.finish();
    assert_complete(&h.server);
    assert!(h.actions() as u64 > step_before);
}

#[test]
fn a_reload_after_the_test_shows_the_score_again() {
    let mut h = Harness::started(Condition::Baseline);
    h.run(3000.0);
    h.finish();
    let score = h.debug()["score"].clone();
    let h = h.reload();
    assert_eq!(h.game.stage(), GameStage::Finished);
    assert_eq!(h.debug()["score"], score);
    assert!(h.game.ui().survey);
    assert_eq!(h.server.count(|k| matches!(k, EventKind::TestEnd { .. })), 1);
}

#[test]
fn a_reload_during_the_test_finishes_it() {
    let mut h = Harness::started(Condition::Baseline);
    h.run(3000.0);
    h.push(Input::Ready);
    h.run(2500.0);
    let mut h = h.reload();
    assert_eq!(h.game.stage(), GameStage::Testing);
    h.run_until(|g| g.ui().survey, 200_000);
    assert_complete(&h.server);
}

#[test]
fn the_survey_link_waits_until_the_whole_log_is_acknowledged() {
    let mut h = Harness::started(Condition::Baseline);
    h.run(3000.0);
    h.server.online = false;
    h.push(Input::Ready);
    h.run_until(|g| g.stage() == GameStage::Finished, 200_000);
    h.run(5000.0);
    assert!(!h.game.ui().survey, "not before the server has it all");
    h.server.online = true;
    h.run_until(|g| g.ui().survey, 30_000);
    assert!(matches!(
        h.server.events.last().unwrap().kind,
        EventKind::TestEnd { .. }
    ));
}

#[test]
fn page_hide_hands_everything_unacknowledged_to_the_beacon() {
    let mut h = Harness::started(Condition::Baseline);
    h.server.online = false;
    h.run(3000.0);
    h.push(Input::PageHidden);
    h.frame();
    let beacons = h.net.beacons.borrow().clone();
    assert!(!beacons.is_empty());
    // The server takes a beacon like any batch.
    h.server.online = true;
    for (i, body) in beacons.iter().enumerate() {
        let seq = serde_json::from_str::<Value>(body).unwrap()["seq"]
            .as_u64()
            .unwrap();
        assert_eq!(seq, i as u64);
        assert_eq!(h.server.post(seq, body).unwrap().status, 200);
    }
    assert!(h.server.events.iter().any(|e| e.kind == EventKind::Start));
}

#[test]
fn ready_ends_training_even_mid_action() {
    let mut h = Harness::started(Condition::Guidance);
    h.run_until(|g| g.debug()["phase"] == "act", 10_000);
    h.push(Input::Ready);
    h.frame();
    assert_eq!(h.game.stage(), GameStage::Testing);
    // Messages are not taken in the test.
    h.drag(400.0, 420.0, -60.0);
    h.right_click(Object::Flour);
    h.run_until(|g| g.ui().survey, 200_000);
    assert_complete(&h.server);
    let after_ready: Vec<&Event> = h
        .server
        .events
        .iter()
        .skip_while(|e| e.kind != EventKind::Ready)
        .collect();
    assert!(
        !after_ready
            .iter()
            .any(|e| matches!(e.kind, EventKind::Reward { .. } | EventKind::Guidance { .. }))
    );
}

#[test]
fn the_text_alternative_follows_the_scene() {
    let mut h = Harness::new(Condition::Baseline);
    let text = h.game.ui().description;
    assert!(text.starts_with("Practice"), "{text}");
    assert!(
        text.contains("On the shelf: the flour, the eggs, the tray (empty)"),
        "{text}"
    );
    h.start();
    h.run_until(|g| g.debug()["step"].as_u64().unwrap() >= 3, 20_000);
    assert!(h.game.ui().description.starts_with("Trial"));
}

#[test]
fn the_display_list_has_the_kitchen_in_it() {
    let mut h = Harness::new(Condition::GazeGuide);
    let mut out = Vec::new();
    h.game.draw(&mut out);
    assert!(out.len() > 40, "{}", out.len());
    h.start();
    h.run(5000.0);
    h.game.draw(&mut out);
    let texts: Vec<String> = out
        .iter()
        .filter_map(|c| match c {
            sophie_client::scene::Cmd::Text { text, .. } => Some(text.clone()),
            _ => None,
        })
        .collect();
    assert!(texts.iter().any(|t| t.starts_with("Trial 1")), "{texts:?}");
    assert!(texts.iter().any(|t| t == "Oven"));
}

#[test]
fn no_test_is_shown_for_longer_than_the_rule_allows() {
    use sophie_client::game::{TEST_PAUSE_MS, TEST_SHOWN_MAX_MS, test_step_ms};
    let cap = World::get(Variant::Online).config().test_step_limit;
    for action_ms in [100, 800, 3000, 60_000] {
        for steps in 1..=cap {
            let shown = TEST_PAUSE_MS + f64::from(steps) * test_step_ms(action_ms, steps);
            assert!(
                shown <= TEST_SHOWN_MAX_MS + 1e-6,
                "{steps} steps of {action_ms} ms: {shown} ms"
            );
        }
    }
    // A short test keeps the normal pace: each action as long as in training.
    assert_eq!(test_step_ms(800, 5), 1050.0);
    assert_eq!(test_step_ms(800, cap), 188.0);
}

/// A seed whose untrained agent's test (Ready right after Start) ends as `wanted` says.
fn seed_whose_test(condition: Condition, wanted: impl Fn(shared::TestResult) -> bool) -> u64 {
    (0..500)
        .find(|&seed| {
            let mut agent = shared::Agent::new(World::get(Variant::Online), condition, seed);
            wanted(agent.run_test())
        })
        .expect("some untrained agent's test ends so")
}

/// Plays a game of `seed` from Start straight to Ready and to the score;
/// returns how long the test was shown (ms of game time).
fn test_shown_ms(condition: Condition, seed: u64) -> (f64, Harness) {
    let mut page = page(condition, false);
    page.config.seed = seed;
    let mut h = Harness::with_page(page);
    h.start();
    h.push(Input::Ready);
    h.frame();
    let ready_at = h.game.time_ms();
    h.run_until(|g| g.stage() == GameStage::Finished, 60_000);
    let shown = h.game.time_ms() - ready_at;
    h.run_until(|g| g.ui().survey, 30_000);
    assert_complete(&h.server);
    (shown, h)
}

#[test]
fn the_longest_test_is_shown_within_twenty_seconds_and_keeps_its_steps() {
    let condition = Condition::Baseline;
    let seed = seed_whose_test(condition, |r| r.outcome == shared::TestOutcome::Truncated);
    let (shown, h) = test_shown_ms(condition, seed);
    // The rule's bound plus the frame the last step ends in.
    assert!(
        shown <= sophie_client::game::TEST_SHOWN_MAX_MS + 1000.0 / 60.0,
        "the test took {shown} ms"
    );
    let cap = h.server.world.config().test_step_limit as usize;
    let test_actions = h
        .server
        .events
        .iter()
        .skip_while(|e| e.kind != EventKind::Ready)
        .filter(|e| matches!(e.kind, EventKind::Action { .. }))
        .count();
    assert_eq!(test_actions, cap, "the walk went to the cap");
    assert!(matches!(
        h.server.events.last().unwrap().kind,
        EventKind::TestEnd {
            outcome: shared::TestOutcome::Truncated,
            ..
        }
    ));
}

#[test]
fn a_short_test_is_shown_at_the_training_pace() {
    use sophie_client::game::{TEST_GAP_MS, TEST_PAUSE_MS};
    let condition = Condition::Baseline;
    let seed = seed_whose_test(condition, |r| (3..=10).contains(&r.steps));
    let (shown, h) = test_shown_ms(condition, seed);
    let steps = h.debug()["test"]["steps"].as_f64().unwrap();
    let normal = f64::from(h.page.config.action_ms) + TEST_GAP_MS;
    // Each step but the last is an action and its gap; the score comes as the last action ends.
    let least = TEST_PAUSE_MS + (steps - 1.0) * normal + f64::from(h.page.config.action_ms);
    assert!(
        shown >= least && shown <= least + 2.0 * 1000.0 / 60.0,
        "{shown} ms for {steps} steps, {least} ms expected"
    );
}

/// The participant's messages as the server stored them, in order.
fn messages(server: &FakeServer) -> Vec<EventKind> {
    server
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Reward { .. } | EventKind::Guidance { .. }))
        .map(|e| e.kind.clone())
        .collect()
}

impl Harness {
    fn touch_down(&mut self, x: f64, y: f64) {
        self.push(Input::PointerDown {
            x,
            y,
            button: 0,
            alt: false,
            touch: true,
        });
        self.frame();
    }

    fn key(&mut self, key: Key) {
        self.push(Input::Key(key));
        self.frame();
    }
}

#[test]
fn a_finger_dragging_sends_the_same_feedback_as_the_mouse() {
    let mut h = Harness::started(Condition::Guidance);
    h.touch_down(400.0, 420.0);
    h.push(Input::PointerMove { x: 400.0, y: 390.0 });
    h.frame();
    h.push(Input::PointerUp { x: 400.0, y: 360.0 });
    h.frame();
    h.drag(400.0, 420.0, -60.0);
    h.run(2000.0);
    let m = messages(&h.server);
    assert_eq!(m.len(), 2, "{m:?}");
    assert_eq!(m[0], m[1], "the finger's and the mouse's drags are one event");
    assert!(matches!(m[0], EventKind::Reward { value, object: None } if value.value() == 0.5));
}

#[test]
fn a_long_press_on_an_object_guides_like_a_right_click() {
    let mut h = Harness::started(Condition::Guidance);
    let (x, y) = h.centre_of(Object::Flour);
    h.touch_down(x, y);
    // A finger is not still: a small wander keeps the press.
    h.push(Input::PointerMove {
        x: x + 5.0,
        y: y + 5.0,
    });
    h.run(teach::LONG_PRESS_MS + 50.0);
    assert_eq!(
        h.debug()["marks"],
        json!(1),
        "guided while the finger is still down"
    );
    h.push(Input::PointerUp {
        x: x + 5.0,
        y: y + 5.0,
    });
    h.frame();
    h.right_click(Object::Flour);
    h.run(2000.0);
    let guided = EventKind::Guidance {
        object: Object::Flour,
    };
    assert_eq!(
        messages(&h.server),
        vec![guided.clone(), guided],
        "no feedback from the press"
    );
}

#[test]
fn a_short_or_moving_press_is_no_guidance() {
    let mut h = Harness::started(Condition::Guidance);
    let (x, y) = h.centre_of(Object::Eggs);
    h.touch_down(x, y);
    h.run(teach::LONG_PRESS_MS / 2.0);
    h.push(Input::PointerUp { x, y });
    h.frame();
    h.touch_down(x, y);
    h.push(Input::PointerMove { x, y: y - 60.0 });
    h.run(teach::LONG_PRESS_MS + 100.0);
    h.push(Input::PointerUp { x, y: y - 60.0 });
    h.frame();
    h.run(2000.0);
    let m = messages(&h.server);
    assert_eq!(m.len(), 1, "only the drag's feedback: {m:?}");
    assert!(matches!(m[0], EventKind::Reward { .. }));
}

#[test]
fn a_long_press_is_no_guidance_where_the_condition_has_none() {
    let mut h = Harness::started(Condition::Baseline);
    let (x, y) = h.centre_of(Object::Flour);
    h.touch_down(x, y);
    h.run(teach::LONG_PRESS_MS + 100.0);
    h.push(Input::PointerUp { x, y });
    h.frame();
    h.run(2000.0);
    assert_eq!(h.debug()["marks"], json!(0));
    assert_eq!(messages(&h.server), vec![]);
}

#[test]
fn the_keyboard_sends_the_same_feedback_and_guidance_as_the_mouse() {
    let mut h = Harness::started(Condition::Guidance);
    h.key(Key::Feedback {
        positive: true,
        strong: false,
    });
    h.drag(400.0, 420.0, -60.0);
    h.key(Key::Feedback {
        positive: false,
        strong: true,
    });
    h.drag(400.0, 420.0, 300.0);
    // Right arrow from nothing highlights the first object, left goes back round.
    h.key(Key::NextObject);
    let first = h.debug()["objects"][0]["name"]
        .as_str()
        .unwrap()
        .parse::<Object>()
        .unwrap();
    h.key(Key::NextObject);
    h.key(Key::PreviousObject);
    h.key(Key::Guide);
    h.right_click(first);
    h.key(Key::Clear);
    h.key(Key::Guide);
    h.run(2000.0);
    let m = messages(&h.server);
    assert_eq!(m.len(), 6, "{m:?}");
    assert_eq!(m[0], m[1], "Up is the mouse's half-strength reward");
    assert_eq!(m[2], m[3], "Shift+Down is a full punishment");
    assert!(matches!(m[2], EventKind::Reward { value, .. } if value.value() == -1.0));
    assert_eq!(m[4], EventKind::Guidance { object: first });
    assert_eq!(
        m[4], m[5],
        "Enter guides as a right-click does; nothing after Escape"
    );
    assert_complete(&h.server);
}

#[test]
fn keyboard_feedback_is_about_the_highlighted_object_with_object_rewards() {
    let mut h = Harness::with_page(page(Condition::Baseline, true));
    h.start();
    h.key(Key::NextObject);
    let first = h.debug()["objects"][0]["name"]
        .as_str()
        .unwrap()
        .parse::<Object>()
        .unwrap();
    h.key(Key::Feedback {
        positive: true,
        strong: true,
    });
    // In baseline the keys guide nothing.
    h.key(Key::Guide);
    h.run(2000.0);
    assert_eq!(
        messages(&h.server),
        vec![EventKind::Reward {
            value: shared::HumanReward::try_from(1.0).unwrap(),
            object: Some(first)
        }]
    );
}

/// Every text the game shows now: on the page and drawn.
fn shown_texts(game: &Game<ManualClock, MemoryStorage, RecordingNetwork>) -> Vec<String> {
    let ui = game.ui();
    let mut texts = vec![ui.description, ui.keys];
    texts.extend(ui.score);
    texts.extend(ui.problem);
    let mut out = Vec::new();
    game.draw(&mut out);
    texts.extend(out.into_iter().filter_map(|c| match c {
        Cmd::Text { text, .. } => Some(text),
        _ => None,
    }));
    texts
}

#[test]
fn a_whole_session_shows_no_missing_message_in_english_or_german() {
    for (strings, practice) in [(ftl::english(), "Practice"), (ftl::german(), "Übung")] {
        let mut page = page(Condition::GazeGuide, true);
        page.strings = strings;
        let mut h = Harness::with_page(page);
        let mut seen: Vec<String> = Vec::new();
        let mut look = |h: &Harness| seen.extend(shown_texts(&h.game));
        look(&h);
        h.key(Key::NextObject);
        look(&h);
        h.start();
        for _ in 0..40 {
            h.run(500.0);
            look(&h);
        }
        h.push(Input::Ready);
        while h.game.stage() != GameStage::Finished {
            h.run(200.0);
            look(&h);
        }
        h.run_until(|g| g.ui().survey, 30_000);
        look(&h);
        let missing: Vec<&String> = seen.iter().filter(|t| t.contains("game-")).collect();
        assert!(missing.is_empty(), "{practice}: {missing:?}");
        assert!(seen.iter().any(|t| t.starts_with(practice)), "{practice}");
    }
    let german = ftl::german();
    assert!(german.get("game-describe-empty-handed").contains("leeren Händen"));
}

#[test]
fn the_practice_hint_speaks_of_fingers_on_a_touch_screen() {
    let footer = |h: &Harness| {
        let mut out = Vec::new();
        h.game.draw(&mut out);
        out.into_iter()
            .filter_map(|c| match c {
                Cmd::Text { text, .. } => Some(text),
                _ => None,
            })
            .find(|t| t.starts_with("Try it"))
            .unwrap()
    };
    let mut h = Harness::new(Condition::Guidance);
    assert!(footer(&h).contains("right-click"));
    h.game.set_touch(true);
    assert!(footer(&h).contains("hold a finger"), "{}", footer(&h));
    // A mouse press on a touch screen: the hint follows the last press.
    h.press(400.0, 400.0, 0, false);
    h.push(Input::PointerUp { x: 400.0, y: 400.0 });
    h.frame();
    assert!(footer(&h).contains("right-click"));
}
