//! The raffle: entries, and the draws.

use super::*;

impl Store {
    /// Enters a surveyed session's participant into the raffle: the entry
    /// gets its own random id and the day only; the session only a flag.
    ///
    /// Nothing in the tables pairs the two. The flag is set in a transaction
    /// of its own, after the entry's: a crash in between leaves an entry
    /// whose session may enter once more (with another address), where the
    /// other order would lose a participant's entry for good. The entry's
    /// transaction writes the whole table anew in a random order, since
    /// both databases place new rows in the order they were written. On
    /// SQLite (the old cells are zeroed, `secure_delete`) the WAL, which
    /// holds both transactions one after the other, is then emptied. All in
    /// one turn of the writers, so no other entry comes in between.
    pub async fn enter_raffle<E: From<StoreError>>(
        &self,
        session_id: &SessionId,
        email: &Email,
        entry_id: &str,
        tickets: u32,
        today: &str,
        admit: impl FnOnce(RaffleCheck) -> Result<(), E>,
    ) -> Result<(), E> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let row: Option<(SessionStage, bool)> =
                sqlx::query_as("SELECT stage, raffle_entered FROM sessions WHERE id = $1")
                    .bind(session_id)
                    .fetch_optional(&mut *tx)
                    .await
                    .map_err(StoreError::from)?;
            let taken: Option<String> = sqlx::query_scalar("SELECT id FROM raffle_entries WHERE email = $1")
                .bind(email.as_str())
                .fetch_optional(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            admit(RaffleCheck {
                session: row,
                email_taken: taken.is_some(),
            })?;
            let mut entries: Vec<RaffleEntryRow> = sqlx::query_as(RAFFLE_ENTRIES)
                .fetch_all(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            entries.push(RaffleEntryRow {
                id: entry_id.to_owned(),
                email: email.as_str().to_owned(),
                tickets: i64::from(tickets),
                entered_on: today.to_owned(),
            });
            rand::seq::SliceRandom::shuffle(entries.as_mut_slice(), &mut rand::rng());
            sqlx::query("DELETE FROM raffle_entries")
                .execute(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            for chunk in entries.chunks(RAFFLE_ENTRIES_PER_INSERT) {
                let rows = (0..chunk.len())
                    .map(|i| format!("({})", parameters(4 * i + 1, 4)))
                    .collect::<Vec<_>>()
                    .join(", ");
                let sql = format!("INSERT INTO raffle_entries (id, email, tickets, entered_on) VALUES {rows}");
                let mut insert = sqlx::query(AssertSqlSafe(sql));
                for entry in chunk {
                    insert = insert
                        .bind(&entry.id)
                        .bind(&entry.email)
                        .bind(entry.tickets)
                        .bind(&entry.entered_on);
                }
                insert.execute(&mut *tx).await.map_err(StoreError::from)?;
            }
            let turn = tx.commit().await?;
            sqlx::query("UPDATE sessions SET raffle_entered = TRUE WHERE id = $1")
                .bind(session_id)
                .execute(db.writer())
                .await
                .map_err(StoreError::from)?;
            db.empty_wal(&turn, "a raffle entry").await;
            Ok(())
        })
    }

    pub async fn raffle_entries(&self) -> Result<Vec<RaffleEntryRow>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(RAFFLE_ENTRIES).fetch_all(db.readers()).await?))
    }

    pub fn stream_raffle_entries(&self) -> BoxStream<'_, Result<RaffleEntryRow, StoreError>> {
        on_db!(self, db => rows(sqlx::query_as(RAFFLE_ENTRIES).fetch(db.readers())))
    }

    pub async fn record_draw(&self, draw: &DrawRecord) -> Result<(), StoreError> {
        on_db!(self, db => {
            let _turn = db.write_turn().await;
            sqlx::query(
                "INSERT INTO raffle_draws (id, drawn_at, seed, requested, entries, tickets, winners) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7)",
            )
            .bind(&draw.id)
            .bind(draw.drawn_at)
            .bind(draw.seed.to_string())
            .bind(draw.requested)
            .bind(draw.entries)
            .bind(draw.tickets)
            .bind(serde_json::to_string(&draw.winners).expect("ids serialise"))
            .execute(db.writer())
            .await?;
            Ok(())
        })
    }
}
