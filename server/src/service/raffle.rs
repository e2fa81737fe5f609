//! The raffle draw: winners weighted by tickets, without replacement, from a
//! seed that is stored and shown, so that anyone holding the entries can
//! repeat the draw.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One entry as the draw sees it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    pub id: String,
    pub tickets: u32,
}

/// Draws up to `winners` distinct entries. The entries are ordered by id
/// first, so the result depends only on the set of entries and the seed.
pub fn draw(entries: &[Entry], winners: usize, seed: u64) -> Vec<Entry> {
    let mut pool: Vec<Entry> = entries.iter().filter(|e| e.tickets > 0).cloned().collect();
    pool.sort_by(|a, b| a.id.cmp(&b.id));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    while out.len() < winners && !pool.is_empty() {
        let total: u64 = pool.iter().map(|e| u64::from(e.tickets)).sum();
        let mut ticket = rng.random_range(0..total);
        let index = pool
            .iter()
            .position(|e| {
                let t = u64::from(e.tickets);
                if ticket < t {
                    true
                } else {
                    ticket -= t;
                    false
                }
            })
            .expect("the ticket falls in some entry");
        out.push(pool.remove(index));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(tickets: &[u32]) -> Vec<Entry> {
        tickets
            .iter()
            .enumerate()
            .map(|(i, &t)| Entry {
                id: format!("e{i:02}"),
                tickets: t,
            })
            .collect()
    }

    #[test]
    fn the_same_seed_draws_the_same_winners_whatever_the_order() {
        let mut e = entries(&[3, 3, 1, 5, 3]);
        let first = draw(&e, 3, 42);
        e.reverse();
        assert_eq!(draw(&e, 3, 42), first);
        assert_eq!(first.len(), 3);
    }

    #[test]
    fn a_winner_is_drawn_once() {
        let e = entries(&[3, 3]);
        let w = draw(&e, 5, 1);
        assert_eq!(w.len(), 2);
        assert_ne!(w[0], w[1]);
    }

    #[test]
    fn more_tickets_win_more_often() {
        let e = entries(&[1, 9]);
        let wins = (0..1000).filter(|&s| draw(&e, 1, s)[0].id == "e01").count();
        // Expected 900; the binomial standard deviation is about 9.5.
        assert!((850..=950).contains(&wins), "{wins}");
    }
}
