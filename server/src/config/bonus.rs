//! `[bonus]`: the rule that turns a participant's test score into a bonus
//! (`participants.csv`'s `bonus`, `bonuses.csv`). None by default.

use serde::{Deserialize, Serialize};

/// An amount of money in ten-thousandths of the currency's unit, so that
/// an amount per point such as 0.0125 is exact and the sum is rounded to
/// cents once, at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Amount(u64);

const PER_UNIT: u64 = 10_000;

impl Amount {
    /// `value` of the currency's unit: finite, not negative, at most four
    /// decimals (the rule's finest step) and below a billion.
    fn parse(key: &str, value: f64) -> Result<Amount, String> {
        if !(0.0..1e9).contains(&value) {
            return Err(format!(
                "bonus.{key} must be a number from 0 to under a billion, not {value}"
            ));
        }
        let scaled = value * PER_UNIT as f64;
        if (scaled - scaled.round()).abs() > 1e-6 {
            return Err(format!("bonus.{key} has more than four decimals: {value}"));
        }
        Ok(Amount(scaled.round() as u64))
    }

    fn as_f64(self) -> f64 {
        self.0 as f64 / PER_UNIT as f64
    }

    /// Rounded to cents (half a cent up) and written with two decimals, as
    /// Prolific's bulk bonus takes it (`4.25`).
    pub fn to_cents_string(self) -> String {
        let cents = (self.0 + PER_UNIT / 200) / (PER_UNIT / 100);
        format!("{}.{:02}", cents / 100, cents % 100)
    }
}

/// The bonus of a completed participant: `base`, plus `per_point` for each
/// point of the test's score, the part by score at most `max`. The source's
/// lab study paid $5 plus up to $10 by the agent's test performance; a
/// rule of that shape is `base = 5.0, max = 10.0` with the `per_point` the
/// researcher chooses (the source does not say how performance was turned
/// into dollars).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "BonusFile", into = "BonusFile")]
pub struct BonusRule {
    currency: String,
    base: Amount,
    per_point: Amount,
    max: Option<Amount>,
}

/// `[bonus]` as written in the study file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BonusFile {
    currency: String,
    #[serde(default)]
    base: f64,
    #[serde(default)]
    per_point: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    max: Option<f64>,
}

impl TryFrom<BonusFile> for BonusRule {
    type Error = String;

    fn try_from(file: BonusFile) -> Result<Self, String> {
        let currency = file.currency.trim().to_owned();
        if currency.len() != 3 || !currency.chars().all(|c| c.is_ascii_uppercase()) {
            return Err(format!(
                "bonus.currency must be a three-letter ISO 4217 code such as USD or GBP, not `{}`",
                file.currency
            ));
        }
        Ok(BonusRule {
            currency,
            base: Amount::parse("base", file.base)?,
            per_point: Amount::parse("per_point", file.per_point)?,
            max: file.max.map(|m| Amount::parse("max", m)).transpose()?,
        })
    }
}

impl From<BonusRule> for BonusFile {
    fn from(rule: BonusRule) -> Self {
        BonusFile {
            currency: rule.currency,
            base: rule.base.as_f64(),
            per_point: rule.per_point.as_f64(),
            max: rule.max.map(Amount::as_f64),
        }
    }
}

impl BonusRule {
    /// The currency of every amount (ISO 4217), as the study file says it.
    pub fn currency(&self) -> &str {
        &self.currency
    }

    /// The bonus of a participant whose test scored `score`.
    pub fn amount(&self, score: u32) -> Amount {
        let by_score = self.per_point.0.saturating_mul(u64::from(score));
        let by_score = self.max.map_or(by_score, |max| by_score.min(max.0));
        Amount(self.base.0.saturating_add(by_score))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(text: &str) -> Result<BonusRule, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn the_lab_studys_shape_five_dollars_plus_up_to_ten_by_score() {
        let rule = rule("currency = \"USD\"\nbase = 5.0\nper_point = 0.15\nmax = 10.0").unwrap();
        assert_eq!(rule.amount(0).to_cents_string(), "5.00");
        assert_eq!(rule.amount(20).to_cents_string(), "8.00");
        assert_eq!(rule.amount(66).to_cents_string(), "14.90");
        assert_eq!(
            rule.amount(67).to_cents_string(),
            "15.00",
            "capped at 10 by score"
        );
        assert_eq!(rule.amount(100).to_cents_string(), "15.00");
        assert_eq!(rule.currency(), "USD");
    }

    #[test]
    fn amounts_are_exact_and_rounded_to_cents_half_up_once() {
        let rule = rule("currency = \"GBP\"\nper_point = 0.005").unwrap();
        // 3 × 0.005 = 0.015: half a cent, up (floating point would give 0.01).
        assert_eq!(rule.amount(3).to_cents_string(), "0.02");
        assert_eq!(rule.amount(1).to_cents_string(), "0.01");
        assert_eq!(rule.amount(0).to_cents_string(), "0.00");
    }

    #[test]
    fn a_bad_rule_is_refused_naming_the_key() {
        for (text, says) in [
            ("currency = \"dollars\"", "bonus.currency"),
            ("currency = \"USD\"\nbase = -1.0", "bonus.base"),
            ("currency = \"USD\"\nper_point = 0.00001", "four decimals"),
            ("currency = \"USD\"\nmax = nan", "bonus.max"),
            ("base = 1.0", "currency"),
            ("currency = \"USD\"\nbonus = 1.0", "unknown field"),
        ] {
            let err = rule(text).unwrap_err();
            assert!(err.contains(says), "{text}: {err}");
        }
    }

    #[test]
    fn a_rule_written_back_reads_the_same() {
        let rule = rule("currency = \"EUR\"\nbase = 2.5\nper_point = 0.0125\nmax = 7.0").unwrap();
        let text = toml::to_string(&rule).unwrap();
        assert_eq!(toml::from_str::<BonusRule>(&text).unwrap(), rule);
    }
}
