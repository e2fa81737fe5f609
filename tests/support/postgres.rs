//! A fresh database on the PostgreSQL server the tests run against
//! (`SOPHIE_TEST_POSTGRES`, a superuser URL; `cargo xtask test` starts a
//! throwaway server), for the test crates that include this file.

/// Creates a database with a random name on `server` and returns its URL.
pub fn create_database(server: &str) -> String {
    let name = format!("t_{:032x}", rand::random::<u128>());
    let admin = server.to_owned();
    let create = name.clone();
    std::thread::spawn(move || {
        use sqlx::Connection;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        runtime.block_on(async {
            let mut conn = sqlx::PgConnection::connect(&admin)
                .await
                .expect("SOPHIE_TEST_POSTGRES answers");
            sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {create}")))
                .execute(&mut conn)
                .await
                .expect("a test database");
            conn.close().await.ok();
        })
    })
    .join()
    .unwrap();
    let base = server.rsplit_once('/').map_or(server, |(base, _)| base);
    format!("{base}/{name}")
}
