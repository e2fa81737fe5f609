//! Names as database text: [`Condition`], [`Variant`], [`SessionStage`] and [`LogStage`]
//! are stored by their `name()` and read back with `FromStr`, in any
//! database of `sqlx` whose text type is `str` (SQLite's `TEXT`,
//! PostgreSQL's `text`). Only with the feature `sqlx`, which only the
//! server enables; a stored name that is none of these is a decode error.

use sqlx::encode::IsNull;
use sqlx::error::BoxDynError;
use sqlx::{Database, Decode, Encode, Type};

use crate::api::SessionStage;
use crate::learner::Condition;
use crate::replay::LogStage;
use crate::world::Variant;

macro_rules! stored_by_name {
    ($($t:ty),* $(,)?) => {$(
        impl<DB: Database> Type<DB> for $t
        where
            str: Type<DB>,
        {
            fn type_info() -> DB::TypeInfo {
                <str as Type<DB>>::type_info()
            }

            fn compatible(ty: &DB::TypeInfo) -> bool {
                <str as Type<DB>>::compatible(ty)
            }
        }

        impl<'q, DB: Database> Encode<'q, DB> for $t
        where
            &'static str: Encode<'q, DB>,
        {
            fn encode_by_ref(&self, buf: &mut DB::ArgumentBuffer) -> Result<IsNull, BoxDynError> {
                <&'static str as Encode<'q, DB>>::encode(self.name(), buf)
            }
        }

        impl<'r, DB: Database> Decode<'r, DB> for $t
        where
            &'r str: Decode<'r, DB>,
        {
            fn decode(value: DB::ValueRef<'r>) -> Result<Self, BoxDynError> {
                Ok(<&'r str as Decode<'r, DB>>::decode(value)?.parse()?)
            }
        }
    )*};
}

stored_by_name!(Condition, Variant, SessionStage, LogStage);
