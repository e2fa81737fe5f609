//! The participant's messages as gestures: a feedback box dragged up
//! (positive, greener) or down (negative, redder), and a guidance mark on
//! an object. Pure geometry and timing; the game decides where they go.

use shared::Object;

/// Dragging this many logical pixels gives a message of size 1.
pub const FULL_SCALE_PX: f64 = 120.0;

/// A release closer to zero than this sends nothing (a click, not a message).
pub const MIN_VALUE: f64 = 0.02;

/// How long a sent box and a guidance mark stay on screen.
pub const AFTERGLOW_MS: f64 = 600.0;
pub const MARK_MS: f64 = 1500.0;

/// The feedback value of a drag from `y0` to `y` (canvas y grows downwards):
/// up is positive, `FULL_SCALE_PX` is 1, rounded to hundredths, in [-1, 1].
pub fn feedback_value(y0: f64, y: f64) -> f64 {
    let raw = ((y0 - y) / FULL_SCALE_PX).clamp(-1.0, 1.0);
    (raw * 100.0).round() / 100.0
}

/// A feedback box being dragged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drag {
    pub x0: f64,
    pub y0: f64,
    pub y: f64,
    /// With object rewards on: the object the press was on.
    pub about: Option<Object>,
}

impl Drag {
    pub fn value(&self) -> f64 {
        feedback_value(self.y0, self.y)
    }
}

/// A message already sent (or tried, in practice), fading out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sent {
    pub x: f64,
    pub y: f64,
    pub value: f64,
    pub about: Option<Object>,
    pub at: f64,
}

/// A guidance mark on an object, fading out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mark {
    pub object: Object,
    pub at: f64,
}

/// On a touch screen, a press held this long without moving is guidance
/// (there is no right button).
pub const LONG_PRESS_MS: f64 = 500.0;

/// A long press may wander this far (logical pixels) and still be one:
/// a finger is not still.
pub const LONG_PRESS_SLOP_PX: f64 = 16.0;

/// The feedback of one key press: half strength, or full with Shift.
pub fn key_feedback_value(positive: bool, strong: bool) -> f64 {
    let size = if strong { 1.0 } else { 0.5 };
    if positive { size } else { -size }
}

/// A key the game takes while the kitchen has the keyboard focus
/// (`docs/devices.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// Up arrow or `+` (positive), down arrow or `-` (negative); Shift for full strength.
    Feedback {
        positive: bool,
        strong: bool,
    },
    /// Right arrow: highlight the next object (left arrow: the previous one).
    NextObject,
    PreviousObject,
    /// Enter or `g`: guide Sophie to the highlighted object.
    Guide,
    /// Escape: no object highlighted.
    Clear,
}

impl Key {
    /// The key of a `KeyboardEvent.key` (with Shift held or not), if the game takes it.
    pub fn from_dom(key: &str, shift: bool) -> Option<Key> {
        Some(match key {
            "ArrowUp" | "+" => Key::Feedback {
                positive: true,
                strong: shift,
            },
            "ArrowDown" | "-" => Key::Feedback {
                positive: false,
                strong: shift,
            },
            "ArrowRight" => Key::NextObject,
            "ArrowLeft" => Key::PreviousObject,
            "Enter" | "g" | "G" => Key::Guide,
            "Escape" => Key::Clear,
            _ => return None,
        })
    }
}

/// What a pointer press means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressKind {
    Feedback,
    Guidance,
}

/// The right button, or the main button with Alt (Option), is guidance;
/// any other press of the main button is feedback.
pub fn press_kind(button: i16, alt: bool) -> Option<PressKind> {
    match (button, alt) {
        (2, _) | (0, true) => Some(PressKind::Guidance),
        (0, false) => Some(PressKind::Feedback),
        _ => None,
    }
}

/// The side of the feedback box for a value: it grows with the size.
pub fn box_size(value: f64) -> f64 {
    24.0 + 56.0 * value.abs()
}

/// The box colour: grey at 0, greener upwards, redder downwards.
pub fn box_colour(value: f64) -> (u8, u8, u8) {
    let v = value.clamp(-1.0, 1.0);
    let grey = 150.0;
    let lerp = |a: f64, b: f64| (a + (b - a) * v.abs()).round() as u8;
    if v >= 0.0 {
        (lerp(grey, 30.0), lerp(grey, 170.0), lerp(grey, 60.0))
    } else {
        (lerp(grey, 200.0), lerp(grey, 30.0), lerp(grey, 30.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dragging_up_is_positive_and_down_is_negative() {
        assert_eq!(feedback_value(300.0, 240.0), 0.5);
        assert_eq!(feedback_value(300.0, 360.0), -0.5);
        assert_eq!(feedback_value(300.0, 300.0), 0.0);
    }

    #[test]
    fn a_long_drag_stops_at_one() {
        assert_eq!(feedback_value(500.0, 0.0), 1.0);
        assert_eq!(feedback_value(0.0, 500.0), -1.0);
    }

    #[test]
    fn values_are_rounded_to_hundredths() {
        let v = feedback_value(100.0, 100.0 - 37.0);
        assert_eq!(v, 0.31);
    }

    #[test]
    fn the_right_button_and_alt_click_are_guidance() {
        assert_eq!(press_kind(2, false), Some(PressKind::Guidance));
        assert_eq!(press_kind(0, true), Some(PressKind::Guidance));
        assert_eq!(press_kind(0, false), Some(PressKind::Feedback));
        assert_eq!(press_kind(1, false), None);
    }

    #[test]
    fn keys_map_to_feedback_and_guidance() {
        assert_eq!(
            Key::from_dom("ArrowUp", false),
            Some(Key::Feedback {
                positive: true,
                strong: false
            })
        );
        assert_eq!(
            Key::from_dom("-", true),
            Some(Key::Feedback {
                positive: false,
                strong: true
            })
        );
        assert_eq!(Key::from_dom("g", false), Some(Key::Guide));
        assert_eq!(Key::from_dom("Tab", false), None);
        assert_eq!(key_feedback_value(true, false), 0.5);
        assert_eq!(key_feedback_value(false, true), -1.0);
    }

    #[test]
    fn the_box_grows_and_colours_with_its_value() {
        assert!(box_size(1.0) > box_size(0.2));
        assert_eq!(box_size(-0.5), box_size(0.5));
        let (r, g, _) = box_colour(1.0);
        assert!(g > r);
        let (r, g, _) = box_colour(-1.0);
        assert!(r > g);
        assert_eq!(box_colour(0.0), (150, 150, 150));
    }
}
