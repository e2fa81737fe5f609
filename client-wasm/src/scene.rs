//! The kitchen as a picture: where everything is on the 800x600 canvas, what
//! is under the cursor, and a display list of simple shapes that
//! `browser.rs` paints with the canvas 2D API. Also the scene in words, for
//! the page's text alternative.

use shared::world::{BowlState, Location, TrayState};
use shared::{Action, Object, Place, State, Variant};

use crate::strings::Strings;
use crate::teach::{self, Drag, Mark, Sent};

pub const WIDTH: f64 = 800.0;
pub const HEIGHT: f64 = 600.0;

/// A colour with alpha in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rgba(pub u8, pub u8, pub u8, pub f64);

impl Rgba {
    pub const fn rgb(r: u8, g: u8, b: u8) -> Rgba {
        Rgba(r, g, b, 1.0)
    }

    pub fn alpha(self, a: f64) -> Rgba {
        Rgba(self.0, self.1, self.2, self.3 * a.clamp(0.0, 1.0))
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

impl Rect {
    pub fn centred(cx: f64, cy: f64, w: f64, h: f64) -> Rect {
        Rect {
            x: cx - w / 2.0,
            y: cy - h / 2.0,
            w,
            h,
        }
    }

    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x && x <= self.x + self.w && y >= self.y && y <= self.y + self.h
    }

    pub fn centre(&self) -> (f64, f64) {
        (self.x + self.w / 2.0, self.y + self.h / 2.0)
    }

    pub fn grow(&self, by: f64) -> Rect {
        Rect {
            x: self.x - by,
            y: self.y - by,
            w: self.w + 2.0 * by,
            h: self.h + 2.0 * by,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    Left,
    Centre,
    Right,
}

/// One shape of the display list.
#[derive(Debug, Clone, PartialEq)]
pub enum Cmd {
    Fill(Rect, Rgba),
    Stroke(Rect, Rgba, f64),
    Disc {
        x: f64,
        y: f64,
        r: f64,
        colour: Rgba,
    },
    Circle {
        x: f64,
        y: f64,
        r: f64,
        colour: Rgba,
        width: f64,
    },
    Line {
        from: (f64, f64),
        to: (f64, f64),
        colour: Rgba,
        width: f64,
        dashed: bool,
    },
    Triangle([(f64, f64); 3], Rgba),
    Text {
        x: f64,
        y: f64,
        text: String,
        size: f64,
        colour: Rgba,
        align: Align,
        bold: bool,
    },
}

/// A message flashing over the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flash {
    Goal,
    Disaster,
}

/// Everything the picture of one frame depends on.
#[derive(Debug, Clone)]
pub struct View<'a> {
    pub variant: Variant,
    /// The state before the action being animated (or the state shown).
    pub from: State,
    /// The state after it.
    pub to: State,
    pub action: Option<Action>,
    /// How far the animation is, 0 to 1.
    pub progress: f64,
    pub gaze: Option<Object>,
    pub flash: Option<(Flash, f64)>,
    pub drag: Option<Drag>,
    pub sent: &'a [Sent],
    pub marks: &'a [Mark],
    pub hover: Option<Object>,
    pub now: f64,
    pub header_left: &'a str,
    pub header_right: &'a str,
    pub footer: &'a str,
    pub practice: bool,
    /// The page's words (`data-strings`).
    pub strings: &'a Strings,
}

const SOPHIE: (f64, f64) = (400.0, 455.0);
const SHELF: Rect = Rect {
    x: 40.0,
    y: 110.0,
    w: 190.0,
    h: 320.0,
};
const TABLE: Rect = Rect {
    x: 255.0,
    y: 250.0,
    w: 290.0,
    h: 18.0,
};
const OVEN: Rect = Rect {
    x: 580.0,
    y: 110.0,
    w: 190.0,
    h: 320.0,
};
const SHELF_BOARDS: [f64; 3] = [200.0, 300.0, 400.0];

fn size(object: Object) -> (f64, f64) {
    match object {
        Object::Flour => (38.0, 48.0),
        Object::Eggs => (52.0, 26.0),
        Object::Tray => (74.0, 18.0),
        Object::Spoon => (16.0, 46.0),
        Object::Bowl => (52.0, 30.0),
    }
}

/// Where an object stands at a place: its centre at the bottom, x and y.
fn slot(variant: Variant, object: Object, place: Place) -> (f64, f64) {
    let lab = variant == Variant::Lab;
    match place {
        Place::Shelf => {
            let (board, x) = match (lab, object) {
                (false, Object::Flour) => (0, 135.0),
                (false, Object::Eggs) => (1, 135.0),
                (false, _) => (2, 135.0),
                (true, Object::Flour) => (0, 95.0),
                (true, Object::Eggs) => (0, 175.0),
                (true, Object::Spoon) => (1, 95.0),
                (true, Object::Bowl) => (1, 170.0),
                (true, Object::Tray) => (2, 135.0),
            };
            (x, SHELF_BOARDS[board])
        }
        Place::Table => {
            let x = match object {
                Object::Flour => 285.0,
                Object::Eggs => 340.0,
                Object::Tray => 412.0,
                Object::Bowl => 482.0,
                Object::Spoon => 528.0,
            };
            (x, TABLE.y)
        }
        Place::Oven => (675.0, 330.0),
    }
}

/// Where Sophie looks when she faces a place.
fn facing_point(place: Place) -> (f64, f64) {
    match place {
        Place::Shelf => (230.0, 330.0),
        Place::Table => (400.0, 270.0),
        Place::Oven => (580.0, 330.0),
    }
}

fn heading(place: Place) -> f64 {
    let (fx, fy) = facing_point(place);
    (fy - SOPHIE.1).atan2(fx - SOPHIE.0)
}

/// The heading between two places, turning the short way round.
fn lerp_angle(a: f64, b: f64, p: f64) -> f64 {
    let mut d = b - a;
    while d > std::f64::consts::PI {
        d -= 2.0 * std::f64::consts::PI;
    }
    while d < -std::f64::consts::PI {
        d += 2.0 * std::f64::consts::PI;
    }
    a + d * p
}

fn ease(p: f64) -> f64 {
    let p = p.clamp(0.0, 1.0);
    p * p * (3.0 - 2.0 * p)
}

fn hands(angle: f64) -> (f64, f64) {
    (SOPHIE.0 + 82.0 * angle.cos(), SOPHIE.1 + 82.0 * angle.sin())
}

/// The box an object occupies in a state (its centre's bottom for placed
/// objects, centred in the hands when held).
fn object_rect(variant: Variant, state: &State, object: Object) -> Rect {
    let (w, h) = size(object);
    match state.location(object) {
        Location::Held => {
            let (hx, hy) = hands(heading(state.agent));
            Rect::centred(hx, hy, w, h)
        }
        location => {
            let place = match location {
                Location::Shelf => Place::Shelf,
                Location::Table => Place::Table,
                _ => Place::Oven,
            };
            let (x, bottom) = slot(variant, object, place);
            Rect {
                x: x - w / 2.0,
                y: bottom - h,
                w,
                h,
            }
        }
    }
}

fn lerp(a: f64, b: f64, p: f64) -> f64 {
    a + (b - a) * p
}

/// Where every object of the variant is drawn in this frame.
pub fn object_boxes(view: &View) -> Vec<(Object, Rect)> {
    let p = ease(view.progress);
    view.variant
        .objects()
        .iter()
        .map(|&o| {
            let a = object_rect(view.variant, &view.from, o);
            let b = object_rect(view.variant, &view.to, o);
            // A held object follows Sophie's turning hands.
            if view.to.location(o) == Location::Held && view.from.location(o) == Location::Held {
                let (hx, hy) = hands(sophie_angle(view));
                return (o, Rect::centred(hx, hy, b.w, b.h));
            }
            let mut r = Rect {
                x: lerp(a.x, b.x, p),
                y: lerp(a.y, b.y, p),
                w: b.w,
                h: b.h,
            };
            if let Some(Action::Use(used, target)) = view.action
                && used == o
            {
                // The tool reaches out to its target and comes back.
                let (tx, ty) = object_rect(view.variant, &view.from, target).centre();
                let (cx, cy) = r.centre();
                let reach = (std::f64::consts::PI * view.progress.clamp(0.0, 1.0)).sin() * 0.7;
                r.x += (tx - cx) * reach;
                r.y += (ty - cy - 20.0) * reach;
            }
            (o, r)
        })
        .collect()
}

/// The box a press has to hit to mean an object: at least 44 pixels square.
fn hit_box(r: &Rect) -> Rect {
    let grow_w = ((44.0 - r.w) / 2.0).max(4.0);
    let grow_h = ((44.0 - r.h) / 2.0).max(4.0);
    Rect {
        x: r.x - grow_w,
        y: r.y - grow_h,
        w: r.w + 2.0 * grow_w,
        h: r.h + 2.0 * grow_h,
    }
}

/// The object under a point, if any (places are not objects). The smaller
/// box wins where boxes overlap.
pub fn object_at(view: &View, x: f64, y: f64) -> Option<Object> {
    hit_boxes(view)
        .into_iter()
        .filter(|(_, r)| r.contains(x, y))
        .min_by(|a, b| (a.1.w * a.1.h).total_cmp(&(b.1.w * b.1.h)))
        .map(|(o, _)| o)
}

/// The hit box of each object, for tests and the debug view.
pub fn hit_boxes(view: &View) -> Vec<(Object, Rect)> {
    object_boxes(view)
        .into_iter()
        .map(|(o, r)| (o, hit_box(&r)))
        .collect()
}

fn sophie_angle(view: &View) -> f64 {
    match view.action {
        Some(Action::Go(_)) => lerp_angle(
            heading(view.from.agent),
            heading(view.to.agent),
            ease(view.progress),
        ),
        _ => heading(view.to.agent),
    }
}

const WALL: Rgba = Rgba::rgb(246, 238, 222);
const FLOOR: Rgba = Rgba::rgb(222, 206, 180);
const WOOD: Rgba = Rgba::rgb(150, 100, 60);
const DARK_WOOD: Rgba = Rgba::rgb(110, 70, 40);
const BRICK: Rgba = Rgba::rgb(176, 72, 50);
const INK: Rgba = Rgba::rgb(40, 36, 32);
const WHITE: Rgba = Rgba::rgb(255, 255, 255);
const YELLOW: Rgba = Rgba::rgb(255, 205, 0);
const GAZE: Rgba = Rgba::rgb(40, 110, 220);

/// How a text is set.
#[derive(Debug, Clone, Copy)]
struct Style {
    size: f64,
    colour: Rgba,
    align: Align,
    bold: bool,
}

/// The scene's labels: bold, centred, in ink.
const LABEL: Style = Style {
    size: 18.0,
    colour: INK,
    align: Align::Centre,
    bold: true,
};

fn text(out: &mut Vec<Cmd>, x: f64, y: f64, s: &str, style: Style) {
    out.push(Cmd::Text {
        x,
        y,
        text: s.to_owned(),
        size: style.size,
        colour: style.colour,
        align: style.align,
        bold: style.bold,
    });
}

fn box_of(boxes: &[(Object, Rect)], object: Object) -> Option<&Rect> {
    boxes.iter().find(|(o, _)| *o == object).map(|(_, r)| r)
}

/// Paints the frame into `out` (cleared first).
pub fn draw(view: &View, out: &mut Vec<Cmd>) {
    out.clear();
    draw_room(out, view.strings);
    let boxes = object_boxes(view);
    let shown = if view.progress >= 0.5 {
        &view.to
    } else {
        &view.from
    };
    if let Some(h) = view.hover
        && let Some(r) = box_of(&boxes, h)
    {
        out.push(Cmd::Fill(r.grow(8.0), Rgba(120, 190, 255, 0.45)));
    }
    for &(o, r) in &boxes {
        if shown.location(o) != Location::Held {
            draw_object(out, o, r, shown, view.strings);
        }
    }
    if let Some(g) = view.gaze
        && let Some(r) = box_of(&boxes, g)
    {
        let (cx, cy) = r.centre();
        let angle = sophie_angle(view);
        let eye = (SOPHIE.0 + 14.0 * angle.cos(), SOPHIE.1 + 14.0 * angle.sin());
        out.push(Cmd::Line {
            from: eye,
            to: (cx, cy),
            colour: GAZE.alpha(0.8),
            width: 3.0,
            dashed: true,
        });
        out.push(Cmd::Circle {
            x: cx,
            y: cy,
            r: r.w.max(r.h) / 2.0 + 12.0,
            colour: GAZE,
            width: 3.0,
        });
    }
    draw_sophie(out, sophie_angle(view), view.strings);
    // Held objects sit in front of her.
    for &(o, r) in &boxes {
        if shown.location(o) == Location::Held {
            draw_object(out, o, r, shown, view.strings);
        }
    }
    for mark in view.marks {
        let age = view.now - mark.at;
        if !(0.0..teach::MARK_MS).contains(&age) {
            continue;
        }
        if let Some(r) = box_of(&boxes, mark.object) {
            let fade = 1.0 - (age / teach::MARK_MS - 0.7).max(0.0) / 0.3;
            let side = r.w.max(r.h) + 18.0;
            let (cx, cy) = r.centre();
            out.push(Cmd::Stroke(
                Rect::centred(cx, cy, side, side),
                YELLOW.alpha(fade),
                5.0,
            ));
        }
    }
    for sent in view.sent {
        let age = view.now - sent.at;
        if (0.0..teach::AFTERGLOW_MS).contains(&age) {
            let fade = 1.0 - age / teach::AFTERGLOW_MS;
            let label = view.strings.get(if view.practice {
                "game-feedback-practice"
            } else {
                "game-feedback-sent"
            });
            let caption = feedback_caption(view.strings, sent.value, sent.about, Some(label));
            draw_feedback(out, sent.x, sent.y - age * 0.05, sent.value, &caption, fade);
        }
    }
    if let Some(drag) = view.drag {
        let caption = feedback_caption(view.strings, drag.value(), drag.about, None);
        draw_feedback(out, drag.x0, drag.y0, drag.value(), &caption, 1.0);
    }
    if let Some((flash, alpha)) = view.flash {
        let (label, colour) = match flash {
            Flash::Goal => (view.strings.get("game-flash-goal"), Rgba::rgb(30, 140, 60)),
            Flash::Disaster => (view.strings.get("game-flash-disaster"), Rgba::rgb(190, 30, 30)),
        };
        out.push(Cmd::Fill(
            Rect {
                x: 0.0,
                y: 300.0,
                w: WIDTH,
                h: 90.0,
            },
            colour.alpha(0.85 * alpha),
        ));
        text(
            out,
            WIDTH / 2.0,
            362.0,
            label,
            Style {
                size: 52.0,
                colour: WHITE.alpha(alpha),
                ..LABEL
            },
        );
    }
    out.push(Cmd::Fill(
        Rect {
            x: 0.0,
            y: 0.0,
            w: WIDTH,
            h: 44.0,
        },
        Rgba(40, 36, 32, 0.88),
    ));
    let header = Style {
        size: 19.0,
        colour: WHITE,
        align: Align::Left,
        ..LABEL
    };
    text(out, 16.0, 29.0, view.header_left, header);
    let right = Style {
        align: Align::Right,
        bold: false,
        ..header
    };
    text(out, WIDTH - 16.0, 29.0, view.header_right, right);
    out.push(Cmd::Fill(
        Rect {
            x: 0.0,
            y: HEIGHT - 44.0,
            w: WIDTH,
            h: 44.0,
        },
        Rgba(255, 255, 255, 0.85),
    ));
    text(
        out,
        WIDTH / 2.0,
        HEIGHT - 16.0,
        view.footer,
        Style { bold: false, ..LABEL },
    );
}

fn draw_room(out: &mut Vec<Cmd>, strings: &Strings) {
    out.push(Cmd::Fill(
        Rect {
            x: 0.0,
            y: 0.0,
            w: WIDTH,
            h: 380.0,
        },
        WALL,
    ));
    out.push(Cmd::Fill(
        Rect {
            x: 0.0,
            y: 380.0,
            w: WIDTH,
            h: HEIGHT - 380.0,
        },
        FLOOR,
    ));
    for i in 0..10 {
        let x = f64::from(i) * 80.0;
        out.push(Cmd::Line {
            from: (x, 380.0),
            to: (x - 40.0, HEIGHT),
            colour: Rgba(190, 170, 140, 0.7),
            width: 1.0,
            dashed: false,
        });
    }
    // The shelf: two sides and three boards.
    out.push(Cmd::Fill(SHELF, Rgba(190, 150, 105, 0.35)));
    out.push(Cmd::Fill(
        Rect {
            x: SHELF.x,
            y: SHELF.y,
            w: 10.0,
            h: SHELF.h,
        },
        DARK_WOOD,
    ));
    out.push(Cmd::Fill(
        Rect {
            x: SHELF.x + SHELF.w - 10.0,
            y: SHELF.y,
            w: 10.0,
            h: SHELF.h,
        },
        DARK_WOOD,
    ));
    for y in SHELF_BOARDS {
        out.push(Cmd::Fill(
            Rect {
                x: SHELF.x,
                y,
                w: SHELF.w,
                h: 10.0,
            },
            WOOD,
        ));
    }
    text(
        out,
        SHELF.x + SHELF.w / 2.0,
        SHELF.y - 10.0,
        strings.get("game-label-shelf"),
        LABEL,
    );
    // The table: a top and two legs.
    out.push(Cmd::Fill(TABLE, WOOD));
    for x in [TABLE.x + 16.0, TABLE.x + TABLE.w - 28.0] {
        out.push(Cmd::Fill(
            Rect {
                x,
                y: TABLE.y + TABLE.h,
                w: 12.0,
                h: 100.0,
            },
            DARK_WOOD,
        ));
    }
    text(out, 400.0, TABLE.y + 60.0, strings.get("game-label-table"), LABEL);
    // The brick oven with its opening.
    out.push(Cmd::Fill(OVEN, BRICK));
    for row in 0..10 {
        let y = OVEN.y + f64::from(row) * 32.0;
        out.push(Cmd::Line {
            from: (OVEN.x, y),
            to: (OVEN.x + OVEN.w, y),
            colour: Rgba(120, 45, 30, 0.8),
            width: 2.0,
            dashed: false,
        });
    }
    out.push(Cmd::Fill(
        Rect {
            x: 615.0,
            y: 250.0,
            w: 120.0,
            h: 90.0,
        },
        Rgba(40, 20, 15, 1.0),
    ));
    out.push(Cmd::Fill(
        Rect {
            x: 625.0,
            y: 325.0,
            w: 100.0,
            h: 8.0,
        },
        Rgba(255, 120, 30, 0.8),
    ));
    text(
        out,
        OVEN.x + OVEN.w / 2.0,
        OVEN.y - 10.0,
        strings.get("game-label-oven"),
        LABEL,
    );
}

fn draw_sophie(out: &mut Vec<Cmd>, angle: f64, strings: &Strings) {
    let (x, y) = SOPHIE;
    let body = Rgba::rgb(120, 80, 170);
    let (c, s) = (angle.cos(), angle.sin());
    out.push(Cmd::Disc {
        x,
        y: y + 6.0,
        r: 40.0,
        colour: Rgba(0, 0, 0, 0.15),
    });
    // A pointer shows her heading even in a small window.
    let tip = (x + 66.0 * c, y + 66.0 * s);
    let left = (x + 28.0 * c - 16.0 * s, y + 28.0 * s + 16.0 * c);
    let right = (x + 28.0 * c + 16.0 * s, y + 28.0 * s - 16.0 * c);
    out.push(Cmd::Triangle([tip, left, right], Rgba::rgb(90, 55, 135)));
    out.push(Cmd::Disc {
        x,
        y,
        r: 36.0,
        colour: body,
    });
    // Hands reach towards the place she faces.
    for side in [-1.0, 1.0] {
        out.push(Cmd::Disc {
            x: x + 34.0 * c - side * 24.0 * s,
            y: y + 34.0 * s + side * 24.0 * c,
            r: 9.0,
            colour: Rgba::rgb(160, 120, 210),
        });
    }
    out.push(Cmd::Disc {
        x,
        y,
        r: 22.0,
        colour: Rgba::rgb(240, 220, 200),
    });
    // Her eyes look where she faces.
    for side in [-1.0, 1.0] {
        out.push(Cmd::Disc {
            x: x + 12.0 * c - side * 8.0 * s,
            y: y + 12.0 * s + side * 8.0 * c,
            r: 4.0,
            colour: INK,
        });
    }
    text(
        out,
        x,
        y + 62.0,
        strings.get("game-label-sophie"),
        Style { size: 16.0, ..LABEL },
    );
}

// What the tray and the bowl hold.
const FLOUR: Rgba = Rgba::rgb(250, 250, 245);
const YOLK: Rgba = Rgba::rgb(245, 185, 60);
const BATTER: Rgba = Rgba::rgb(240, 215, 130);

fn draw_object(out: &mut Vec<Cmd>, object: Object, r: Rect, state: &State, strings: &Strings) {
    let (cx, cy) = r.centre();
    match object {
        Object::Flour => {
            out.push(Cmd::Fill(r, Rgba::rgb(236, 226, 200)));
            out.push(Cmd::Stroke(r, Rgba::rgb(160, 140, 100), 1.5));
            text(
                out,
                cx,
                cy + 5.0,
                strings.get("game-label-flour-bag"),
                Style { size: 10.0, ..LABEL },
            );
        }
        Object::Eggs => {
            out.push(Cmd::Fill(r, Rgba::rgb(170, 160, 140)));
            for i in 0..3 {
                out.push(Cmd::Disc {
                    x: r.x + r.w * (0.2 + 0.3 * f64::from(i)),
                    y: r.y + 4.0,
                    r: 8.0,
                    colour: Rgba::rgb(252, 248, 236),
                });
            }
        }
        Object::Tray => {
            let contents = match state.tray {
                TrayState::Empty => None,
                TrayState::Flour => Some((FLOUR, 8.0)),
                TrayState::Eggs => Some((YOLK, 8.0)),
                TrayState::Batter => Some((BATTER, 10.0)),
                TrayState::Baked => Some((Rgba::rgb(150, 90, 40), 18.0)),
            };
            if let Some((colour, h)) = contents {
                out.push(Cmd::Fill(
                    Rect {
                        x: r.x + 6.0,
                        y: r.y - h + 4.0,
                        w: r.w - 12.0,
                        h,
                    },
                    colour,
                ));
            }
            out.push(Cmd::Fill(r, Rgba::rgb(90, 92, 104)));
        }
        Object::Spoon => {
            out.push(Cmd::Fill(
                Rect {
                    x: cx - 3.0,
                    y: r.y + 12.0,
                    w: 6.0,
                    h: r.h - 12.0,
                },
                Rgba::rgb(150, 150, 160),
            ));
            out.push(Cmd::Disc {
                x: cx,
                y: r.y + 9.0,
                r: 8.0,
                colour: Rgba::rgb(170, 170, 180),
            });
        }
        Object::Bowl => {
            let (a, b) = match state.bowl {
                BowlState::Empty => (None, None),
                BowlState::Flour => (Some(FLOUR), None),
                BowlState::Eggs => (Some(YOLK), None),
                BowlState::Both => (Some(FLOUR), Some(YOLK)),
                BowlState::Mixed => (Some(BATTER), None),
            };
            if let Some(a) = a {
                let w = if b.is_some() { r.w / 2.0 - 4.0 } else { r.w - 8.0 };
                out.push(Cmd::Fill(
                    Rect {
                        x: r.x + 4.0,
                        y: r.y - 4.0,
                        w,
                        h: 10.0,
                    },
                    a,
                ));
                if let Some(b) = b {
                    out.push(Cmd::Fill(
                        Rect {
                            x: cx,
                            y: r.y - 4.0,
                            w,
                            h: 10.0,
                        },
                        b,
                    ));
                }
            }
            out.push(Cmd::Fill(r, Rgba::rgb(70, 130, 170)));
            out.push(Cmd::Fill(
                Rect {
                    x: r.x,
                    y: r.y,
                    w: r.w,
                    h: 5.0,
                },
                Rgba::rgb(100, 160, 200),
            ));
        }
    }
}

/// A feedback box's caption: its value, the object it is about, and
/// whether it was sent (or tried in practice).
fn feedback_caption(strings: &Strings, value: f64, about: Option<Object>, label: Option<&str>) -> String {
    let mut caption = format!("{value:+.2}");
    if let Some(o) = about {
        caption = strings.format(
            "game-feedback-about",
            &[
                ("value", &caption),
                ("object", &object_words(strings, o, Case::Accusative)),
            ],
        );
    }
    if let Some(l) = label {
        caption.push_str(" (");
        caption.push_str(l);
        caption.push(')');
    }
    caption
}

fn draw_feedback(out: &mut Vec<Cmd>, x: f64, y: f64, value: f64, caption: &str, alpha: f64) {
    let side = teach::box_size(value);
    let (r, g, b) = teach::box_colour(value);
    let rect = Rect::centred(x, y, side, side);
    out.push(Cmd::Fill(rect, Rgba(r, g, b, alpha)));
    out.push(Cmd::Stroke(rect, WHITE.alpha(alpha), 2.0));
    // The value as a vertical bar beside the box: up from the middle is positive.
    let half = teach::FULL_SCALE_PX / 2.0;
    let bar_x = x + side / 2.0 + 14.0;
    out.push(Cmd::Fill(
        Rect {
            x: bar_x,
            y: y - half,
            w: 10.0,
            h: 2.0 * half,
        },
        Rgba(60, 60, 60, 0.35 * alpha),
    ));
    let filled = value * half;
    out.push(Cmd::Fill(
        Rect {
            x: bar_x,
            y: y - filled.max(0.0),
            w: 10.0,
            h: filled.abs(),
        },
        Rgba(r, g, b, alpha),
    ));
    out.push(Cmd::Line {
        from: (bar_x - 3.0, y),
        to: (bar_x + 13.0, y),
        colour: INK.alpha(alpha),
        width: 1.5,
        dashed: false,
    });
    text(
        out,
        x,
        y - side / 2.0 - 8.0,
        caption,
        Style {
            size: 14.0,
            colour: INK.alpha(alpha),
            ..LABEL
        },
    );
}

/// A noun's grammatical case, for the languages that decline it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Case {
    Nominative,
    Accusative,
}

/// An object with its article (`game-object-flour`, `-acc`).
pub fn object_words(strings: &Strings, object: Object, case: Case) -> String {
    let suffix = match case {
        Case::Nominative => "",
        Case::Accusative => "-acc",
    };
    strings.format(&format!("game-object-{}{suffix}", object.name()), &[])
}

/// What the tray or the bowl holds, as its message id.
fn contents_id(object: Object, state: &State) -> Option<&'static str> {
    Some(match object {
        Object::Tray => match state.tray {
            TrayState::Empty => "game-contents-empty",
            TrayState::Flour => "game-contents-flour",
            TrayState::Eggs => "game-contents-eggs",
            TrayState::Batter => "game-contents-batter",
            TrayState::Baked => "game-contents-baked",
        },
        Object::Bowl => match state.bowl {
            BowlState::Empty => "game-contents-empty",
            BowlState::Flour => "game-contents-flour",
            BowlState::Eggs => "game-contents-eggs",
            BowlState::Both => "game-contents-both",
            BowlState::Mixed => "game-contents-mixed",
        },
        _ => return None,
    })
}

/// An object with what it holds, if it holds anything.
fn object_with_contents(strings: &Strings, object: Object, state: &State, case: Case) -> String {
    let words = object_words(strings, object, case);
    match contents_id(object, state) {
        Some(id) => strings.format(
            "game-describe-with-contents",
            &[("object", &words), ("contents", strings.get(id))],
        ),
        None => words,
    }
}

/// The state in words, for the page's text alternative.
pub fn describe(strings: &Strings, variant: Variant, state: &State) -> String {
    let place = strings.format(&format!("game-place-{}", state.agent.name()), &[]);
    let mut out = match state.held() {
        Some(o) => strings.format(
            "game-describe-holds",
            &[
                ("place", &place),
                (
                    "object",
                    &object_with_contents(strings, o, state, Case::Accusative),
                ),
            ],
        ),
        None => strings.format("game-describe-empty-handed", &[("place", &place)]),
    };
    for (id, location) in [
        ("game-describe-on-shelf", Location::Shelf),
        ("game-describe-on-table", Location::Table),
        ("game-describe-in-oven", Location::Oven),
    ] {
        let here: Vec<String> = variant
            .objects()
            .iter()
            .filter(|&&o| state.location(o) == location)
            .map(|&o| object_with_contents(strings, o, state, Case::Nominative))
            .collect();
        if here.is_empty() && location == Location::Oven {
            continue;
        }
        let objects = if here.is_empty() {
            strings.get("game-describe-nothing").to_owned()
        } else {
            here.join(", ")
        };
        out.push(' ');
        out.push_str(&strings.format(id, &[("objects", &objects)]));
    }
    out
}

/// An action in words, after Sophie's name, for the status line.
pub fn action_words(strings: &Strings, action: Action) -> String {
    let acc = |o| object_words(strings, o, Case::Accusative);
    match action {
        Action::Go(shared::Dir::Left) => strings.get("game-action-left").to_owned(),
        Action::Go(shared::Dir::Right) => strings.get("game-action-right").to_owned(),
        Action::PickUp(o) => strings.format("game-action-pick-up", &[("object", &acc(o))]),
        Action::PutDown(o) => strings.format("game-action-put-down", &[("object", &acc(o))]),
        Action::Use(o, t) => strings.format("game-action-use", &[("object", &acc(o)), ("target", &acc(t))]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::{Dir, Kitchen, World};
    use std::sync::LazyLock;

    static ENGLISH: LazyLock<Strings> = LazyLock::new(crate::ftl::english);
    static GERMAN: LazyLock<Strings> = LazyLock::new(crate::ftl::german);

    fn view(state: State) -> View<'static> {
        View {
            variant: Variant::Online,
            from: state,
            to: state,
            action: None,
            progress: 1.0,
            gaze: None,
            flash: None,
            drag: None,
            sent: &[],
            marks: &[],
            hover: None,
            now: 0.0,
            header_left: "",
            header_right: "",
            footer: "",
            practice: false,
            strings: &ENGLISH,
        }
    }

    #[test]
    fn every_object_can_be_hit_where_it_is_drawn() {
        for variant in Variant::ALL {
            let mut v = view(State::INITIAL);
            v.variant = variant;
            for (o, r) in object_boxes(&v) {
                let (x, y) = r.centre();
                assert_eq!(object_at(&v, x, y), Some(o), "{variant} {o}");
            }
        }
    }

    #[test]
    fn in_every_state_of_both_kitchens_each_object_can_be_pointed_at() {
        for variant in Variant::ALL {
            let world = World::get(variant);
            for id in world.state_ids() {
                let mut v = view(world.state(id));
                v.variant = variant;
                for (o, r) in object_boxes(&v) {
                    let (x, y) = r.centre();
                    assert_eq!(
                        object_at(&v, x, y),
                        Some(o),
                        "{variant} {o} in {:?}",
                        world.state(id)
                    );
                }
            }
        }
    }

    #[test]
    fn places_and_empty_floor_are_not_objects() {
        let v = view(State::INITIAL);
        assert_eq!(object_at(&v, 400.0, 255.0), None, "the empty table");
        assert_eq!(object_at(&v, 675.0, 300.0), None, "the empty oven");
        assert_eq!(object_at(&v, 400.0, 560.0), None);
    }

    #[test]
    fn a_held_object_is_drawn_in_sophies_hands_towards_her_heading() {
        let world = World::get(Variant::Online);
        let mut kitchen = Kitchen::new(world);
        kitchen.step(Action::PickUp(Object::Tray)).unwrap();
        let at_shelf = object_rect(Variant::Online, &kitchen.state(), Object::Tray).centre();
        kitchen.step(Action::Go(Dir::Right)).unwrap();
        let at_table = object_rect(Variant::Online, &kitchen.state(), Object::Tray).centre();
        assert!(at_shelf.0 < SOPHIE.0, "facing the shelf on the left");
        assert!(
            at_table.1 < SOPHIE.1 && (at_table.0 - SOPHIE.0).abs() < 5.0,
            "facing the table"
        );
    }

    #[test]
    fn objects_move_smoothly_during_an_action() {
        let world = World::get(Variant::Online);
        let mut kitchen = Kitchen::new(world);
        let from = kitchen.state();
        let to = kitchen.step(Action::PickUp(Object::Flour)).unwrap().observation;
        let mut v = view(from);
        v.to = to;
        v.action = Some(Action::PickUp(Object::Flour));
        let at = |p: f64, v: &mut View| {
            v.progress = p;
            object_boxes(v)
                .into_iter()
                .find(|(o, _)| *o == Object::Flour)
                .unwrap()
                .1
        };
        let (a, m, b) = (at(0.0, &mut v), at(0.5, &mut v), at(1.0, &mut v));
        assert!(m.x > a.x.min(b.x) - 1.0 && m.x < a.x.max(b.x) + 1.0);
        assert_ne!(a, b);
    }

    #[test]
    fn the_display_list_shows_messages_only_while_they_last() {
        let mut out = Vec::new();
        let marks = [Mark {
            object: Object::Eggs,
            at: 0.0,
        }];
        let mut v = view(State::INITIAL);
        v.marks = &marks;
        v.now = 100.0;
        draw(&v, &mut out);
        let yellow = |out: &Vec<Cmd>| {
            out.iter()
                .any(|c| matches!(c, Cmd::Stroke(_, Rgba(255, 205, 0, _), _)))
        };
        assert!(yellow(&out));
        v.now = teach::MARK_MS + 1.0;
        draw(&v, &mut out);
        assert!(!yellow(&out));
    }

    #[test]
    fn the_scene_in_words_names_where_everything_is() {
        let world = World::get(Variant::Online);
        let mut kitchen = Kitchen::new(world);
        assert_eq!(
            describe(&ENGLISH, Variant::Online, &kitchen.state()),
            "Sophie faces the shelf with empty hands. On the shelf: the flour, the eggs, the tray (empty). On the table: nothing."
        );
        kitchen.step(Action::PickUp(Object::Tray)).unwrap();
        kitchen.step(Action::Go(Dir::Right)).unwrap();
        let text = describe(&ENGLISH, Variant::Online, &kitchen.state());
        assert!(
            text.starts_with("Sophie faces the table and holds the tray (empty)."),
            "{text}"
        );
        assert!(
            describe(&GERMAN, Variant::Online, &kitchen.state())
                .starts_with("Sophie steht vor dem Tisch und hält das Blech (leer)."),
        );
        assert_eq!(
            action_words(&GERMAN, Action::PickUp(Object::Spoon)),
            "nimmt den Löffel"
        );
    }

    #[test]
    fn every_word_of_the_picture_comes_from_the_strings() {
        // With no strings at all, every text drawn is a message id.
        let none = Strings::default();
        let mut kitchen = Kitchen::new(World::get(Variant::Lab));
        kitchen.step(Action::PickUp(Object::Bowl)).unwrap();
        let mut v = view(kitchen.state());
        v.variant = Variant::Lab;
        v.strings = &none;
        v.flash = Some((Flash::Goal, 1.0));
        let sent = [Sent {
            x: 400.0,
            y: 300.0,
            value: 0.5,
            about: Some(Object::Eggs),
            at: 0.0,
        }];
        v.sent = &sent;
        let mut out = Vec::new();
        draw(&v, &mut out);
        let texts: Vec<&str> = out
            .iter()
            .filter_map(|c| match c {
                // The status bar's texts are the caller's (empty here).
                Cmd::Text { text, .. } if !text.is_empty() => Some(text.as_str()),
                _ => None,
            })
            .collect();
        assert!(texts.len() >= 6, "{texts:?}");
        for text in texts {
            assert!(
                text.starts_with("game-") || text.starts_with('+'),
                "{text:?} is compiled in"
            );
        }
        let words = describe(&none, Variant::Lab, &kitchen.state());
        for word in words.split_whitespace() {
            assert!(word.starts_with("game-"), "{word:?} in {words:?}");
        }
    }

    #[test]
    fn the_shipped_catalogues_have_the_same_messages() {
        let en: Vec<&str> = ENGLISH.ids().collect();
        let de: Vec<&str> = GERMAN.ids().collect();
        assert_eq!(en, de);
        assert!(en.iter().all(|id| id.starts_with("game-")));
        for (id, text) in en.iter().map(|id| (id, GERMAN.get(id))) {
            assert!(!text.trim().is_empty(), "{id} is empty in German");
        }
    }
}
